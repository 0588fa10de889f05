//! `simulate_response_batch`: arrays in, the GIL released for the whole batch, arrays out.

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use peginsert_core::{ResponseBuffers, TimeGrid, WrenchFrame, batch, simulate_response_batch};
use pyo3::prelude::*;

use crate::alloc;
use crate::convert::rows;
use crate::errors::{IntoPyResult, parameter_error};
use crate::robot::PyScara;

/// Output arrays of a response batch: `(t, q, qd, deflection, deflection_rate, status, steps,
/// rejected)`.
type ResponseArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<u32>>,
);

#[pyfunction]
#[pyo3(signature = (robot, q0s, wrenches, *, duration, dt, wrench_frame, sample_every, tolerances = None, threads = None))]
pub fn simulate_response<'py>(
    py: Python<'py>,
    robot: &PyScara,
    q0s: &Bound<'py, PyAny>,
    wrenches: &Bound<'py, PyAny>,
    duration: f64,
    dt: f64,
    wrench_frame: &str,
    sample_every: usize,
    tolerances: Option<(f64, f64, f64)>,
    threads: Option<usize>,
) -> PyResult<ResponseArrays<'py>> {
    let integrator = crate::insertion::integrator(tolerances);
    let frame = match wrench_frame {
        "hand" => WrenchFrame::Hand,
        "base" => WrenchFrame::Base,
        other => {
            return Err(parameter_error(
                py,
                "wrench_frame",
                other,
                "'hand' or 'base'",
            ));
        }
    };
    let q0s = rows::<3>(q0s, "q0s")?;
    let wrenches = rows::<3>(wrenches, "wrenches")?;
    let grid = TimeGrid::try_new(dt, duration, sample_every).into_py_result(py)?;
    let (n, ns) = (q0s.len(), grid.n_samples());
    let model = &robot.inner;
    // Checked before anything is allocated: a huge request is a MemoryError, not an abort.
    let per_sample = |what: &str| alloc::zeroed::<f64>(what, &[n, ns, 3]);
    let bytes = alloc::elements("simulate_response", &[4, n, ns, 3], 8)? * 8;
    alloc::check_total("simulate_response", bytes)?;
    let mut bufs: [Vec<f64>; 4] = [
        per_sample("q")?,
        per_sample("qd")?,
        per_sample("deflection")?,
        per_sample("deflection_rate")?,
    ];
    let mut status = alloc::zeroed::<u8>("status", &[n])?;
    let (mut steps, mut rejected) = (
        alloc::zeroed::<u32>("steps", &[n])?,
        alloc::zeroed::<u32>("rejected", &[n])?,
    );
    let computed = py.detach(|| {
        let [q, qd, deflection, deflection_rate] = &mut bufs;
        batch::install(threads, || {
            simulate_response_batch(
                model,
                &q0s,
                &wrenches,
                frame,
                &grid,
                integrator,
                ResponseBuffers {
                    q,
                    qd,
                    deflection,
                    deflection_rate,
                    status: &mut status,
                    steps: &mut steps,
                    rejected: &mut rejected,
                },
            )
        })
        .and_then(|r| r)
        .map(|()| (bufs, status, steps, rejected))
    });
    let (bufs, status, steps, rejected) = computed.into_py_result(py)?;
    let [q, qd, deflection, rate] = bufs.map(|b| PyArray1::from_vec(py, b).reshape([n, ns, 3]));
    Ok((
        PyArray1::from_vec(py, grid.sample_times()),
        q?,
        qd?,
        deflection?,
        rate?,
        PyArray1::from_vec(py, status),
        PyArray1::from_vec(py, steps),
        PyArray1::from_vec(py, rejected),
    ))
}
