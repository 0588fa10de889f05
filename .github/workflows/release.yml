# Release wheels: one abi3 wheel per platform (the bindings build with pyo3's abi3-py310, so
# each wheel serves every CPython from 3.10 on), plus the sdist. Adapted from the workflow that
# `maturin generate-ci github` writes. Runs on a version tag or by hand; the test suite itself is
# `.ci/run` (the README's test command), not this file.
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

jobs:
  linux:
    runs-on: ubuntu-22.04
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
      - name: Build the wheel (manylinux)
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist
          manylinux: auto
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-linux-${{ matrix.target }}
          path: dist
      - name: Smoke test (x86_64, oldest and newest supported Python)
        if: matrix.target == 'x86_64'
        shell: bash
        run: |
          set -e
          for py in 3.10 3.13; do
            uv venv --python "$py" ".venv-$py" || python3 -m venv ".venv-$py"
            source ".venv-$py/bin/activate"
            pip install --find-links dist peginsert
            peginsert plan --no-progress
            deactivate
          done
      - name: Smoke test (aarch64 under QEMU; the portable kernels)
        if: matrix.target == 'aarch64'
        uses: uraimo/run-on-arch-action@v3
        with:
          arch: aarch64
          distro: ubuntu24.04
          githubToken: ${{ github.token }}
          install: |
            apt-get update
            apt-get install -y --no-install-recommends python3 python3-venv python3-pip
          run: |
            set -e
            python3 -m venv .venv
            . .venv/bin/activate
            pip install --find-links dist peginsert
            python -c "import peginsert._core as c; assert c.simd_isa() == 'portable', c.simd_isa()"
            peginsert plan --no-progress

  macos:
    strategy:
      matrix:
        include:
          - runner: macos-15-intel
            target: x86_64
          - runner: macos-latest
            target: aarch64
    runs-on: ${{ matrix.runner }}
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-macos-${{ matrix.target }}
          path: dist
      - name: Smoke test
        run: |
          set -e
          python -m venv .venv
          source .venv/bin/activate
          pip install --find-links dist peginsert
          peginsert plan --no-progress

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
          architecture: x64
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-windows-x64
          path: dist
      - name: Smoke test
        shell: bash
        run: |
          set -e
          python -m venv .venv
          source .venv/Scripts/activate
          pip install --find-links dist peginsert
          peginsert plan --no-progress

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v6
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-sdist
          path: dist

  publish:
    name: Publish to PyPI
    runs-on: ubuntu-latest
    if: startsWith(github.ref, 'refs/tags/')
    needs: [linux, macos, windows, sdist]
    permissions:
      id-token: write  # trusted publishing
      contents: read
    steps:
      - uses: actions/download-artifact@v7
        with:
          pattern: wheels-*
          merge-multiple: true
          path: dist
      - uses: pypa/gh-action-pypi-publish@release/v1
