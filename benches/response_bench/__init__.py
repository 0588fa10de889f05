"""The parts of ``benches/bench_response.py``: the workload (:mod:`.workload`), peginsert's run
(:mod:`.subject`), the timing and checking harness (:mod:`.harness`), the numpy reference
(:mod:`.reference`), the MuJoCo model (:mod:`.mujoco_model`), the machine description
(:mod:`.machine`) and the report (:mod:`.report`)."""
