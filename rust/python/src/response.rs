//! `simulate_response_batch`: arrays in, the GIL released for the whole batch, arrays out.

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use peginsert_core::{ResponseOutputs, TimeGrid, WrenchFrame, batch, simulate_response_batch};
use pyo3::prelude::*;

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
    let mut outputs = ResponseOutputs::try_new(q0s.len(), grid.n_samples()).into_py_result(py)?;
    let model = &robot.inner;
    let computed = py.detach(|| {
        batch::install(threads, || {
            simulate_response_batch(
                model,
                &q0s,
                &wrenches,
                frame,
                &grid,
                integrator,
                outputs.buffers(),
            )
        })
        .and_then(|r| r)
    });
    computed.into_py_result(py)?;
    let dims = outputs.sample_dims();
    let ResponseOutputs {
        q,
        qd,
        deflection,
        deflection_rate,
        status,
        steps,
        rejected,
        ..
    } = outputs;
    let [q, qd, deflection, rate] =
        [q, qd, deflection, deflection_rate].map(|b| PyArray1::from_vec(py, b).reshape(dims));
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
