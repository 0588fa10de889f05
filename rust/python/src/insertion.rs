//! `simulate_insertion`: the closed-loop contact simulation, batched, GIL released.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use peginsert_core::scenario::N_COLUMNS;
use peginsert_core::{
    Abort, Command, FieldValues, Finish, InsertionOutputs, InsertionSetup, Integrator, LaneEnd,
    Measure, OUTPUT_FIELDS, Profile, Reaction, TimeGrid, Tolerances, WristSensor, batch,
    simulate_insertion_batch,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{rows, slice1, vec3};
use crate::errors::{IntoPyResult, parameter_error, shape_error};
use crate::robot::PyScara;

/// A profile spec from Python: `knots (K, 4)` and `phase_ends (P-1,)`.
type ProfileSpec<'py> = (PyReadonlyArray2<'py, f64>, Vec<f64>);
/// A finish spec: `(start, speed, acceleration, target)`.
type FinishSpec = (f64, f64, f64, f64);
/// A command spec: its profile, and optionally its reaction
/// `(arm_from, arm_until, crossing, finish)`.
type CommandSpec<'py> = (
    ProfileSpec<'py>,
    Option<(f64, f64, ProfileSpec<'py>, FinishSpec)>,
);
/// A sensor spec: `(sample_period, noise_n, threshold_n, measure, latency, signal_cycle)`.
type SensorSpec = (f64, f64, f64, String, f64, f64);

/// Converts a `(knots (K, 4), phase_ends (P-1,))` pair into a validated profile.
fn profile(py: Python<'_>, field: &str, (knots, ends): ProfileSpec<'_>) -> PyResult<Profile> {
    let shape = knots.shape();
    if shape[1] != 4 {
        let found = format!("({}, {})", shape[0], shape[1]);
        return Err(shape_error(py, format!("{field}.knots"), found, "(K, 4)"));
    }
    let flat = knots.as_slice().map_err(|_| {
        shape_error(
            py,
            format!("{field}.knots"),
            "non-contiguous",
            "a C-contiguous array",
        )
    })?;
    let knots = flat
        .chunks_exact(4)
        .map(|k| [k[0], k[1], k[2], k[3]])
        .collect();
    Profile::try_new(field, knots, ends).into_py_result(py)
}

/// Converts command specs into validated commands.
fn commands(
    py: Python<'_>,
    specs: Vec<CommandSpec<'_>>,
    sensor: Option<&WristSensor>,
) -> PyResult<Vec<Command>> {
    specs
        .into_iter()
        .enumerate()
        .map(|(i, (spec, reaction))| {
            let field = format!("commands[{i}]");
            let p = profile(py, &field, spec)?;
            match reaction {
                None => Ok(Command::plain(p)),
                Some((arm_from, arm_until, crossing, (start, speed, acceleration, target))) => {
                    let crossing = profile(py, &format!("{field}.crossing"), crossing)?;
                    let max_delay = sensor.map_or(f64::NAN, WristSensor::max_delay);
                    let reaction = Reaction {
                        arm_from,
                        arm_until,
                        crossing,
                        finish: Finish {
                            start,
                            speed,
                            acceleration,
                            target,
                        },
                    };
                    Command::triggered(&field, p, reaction, max_delay).into_py_result(py)
                }
            }
        })
        .collect()
}

/// The integrator of a `(rtol, atol, force_tol)` spec: error-controlled; None: the fixed step.
pub(crate) fn integrator(tolerances: Option<(f64, f64, f64)>) -> Integrator {
    tolerances.map_or(Integrator::Fixed, |(rtol, atol, force_tol)| {
        Integrator::Adaptive(Tolerances {
            rtol,
            atol,
            force_tol,
        })
    })
}

/// The sensor of a spec (its values are checked by the core).
fn sensor(py: Python<'_>, spec: Option<SensorSpec>) -> PyResult<Option<WristSensor>> {
    let Some((sample_period, noise_n, threshold_n, measure, latency, signal_cycle)) = spec else {
        return Ok(None);
    };
    let Some(measure) = Measure::from_name(&measure) else {
        let names: Vec<String> = Measure::ALL
            .iter()
            .map(|m| format!("'{}'", m.name()))
            .collect();
        return Err(parameter_error(
            py,
            "sensor.measure",
            measure,
            format!("one of {}", names.join(", ")),
        ));
    };
    Ok(Some(WristSensor {
        sample_period,
        noise_n,
        threshold_n,
        measure,
        latency,
        signal_cycle,
    }))
}

/// When the controller reacts to touches detected at `detect_time` (s, each case's clock; NaN:
/// none, giving NaN) in the cases keyed `case_keys`, as the simulation schedules them
/// ([`WristSensor::reaction_time`]); the sensor's values are checked against the step `dt`.
/// Checks a sensor spec `(sample_period, noise_n, threshold_n, measure, latency,
/// signal_cycle)` as a simulation does (and against the step `dt` when given): raises the
/// ParameterError the core would, in its words.
#[pyfunction]
#[pyo3(signature = (sensor_, *, dt = None))]
pub fn check_sensor(py: Python<'_>, sensor_: SensorSpec, dt: Option<f64>) -> PyResult<()> {
    let Some(sensor) = sensor(py, Some(sensor_))? else {
        unreachable!("a spec gives a sensor")
    };
    match dt {
        Some(dt) => sensor.steps_per_sample(dt).map(|_| ()),
        None => sensor.check(),
    }
    .into_py_result(py)
}

#[pyfunction]
#[pyo3(signature = (sensor_, detect_time, case_keys, *, dt))]
pub fn reaction_times<'py>(
    py: Python<'py>,
    sensor_: SensorSpec,
    detect_time: PyReadonlyArray1<'py, f64>,
    case_keys: PyReadonlyArray1<'py, u64>,
    dt: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let Some(sensor) = sensor(py, Some(sensor_))? else {
        unreachable!("a spec gives a sensor")
    };
    sensor.steps_per_sample(dt).into_py_result(py)?;
    let t = slice1(py, &detect_time, "detect_time")?;
    let keys = slice1(py, &case_keys, "case_keys")?;
    if t.len() != keys.len() {
        return Err(shape_error(
            py,
            "case_keys",
            format!("({},)", keys.len()),
            format!("({},), one per detect_time", t.len()),
        ));
    }
    let out: Vec<f64> = t
        .iter()
        .zip(keys)
        .map(|(&t, &k)| {
            if t.is_nan() {
                f64::NAN
            } else {
                sensor.reaction_time(t, k)
            }
        })
        .collect();
    Ok(PyArray1::from_vec(py, out))
}

#[pyfunction]
#[pyo3(signature = (
    robot, q0, scenarios, commands_, command_ids, case_keys, *,
    friction_velocity, sensor_height, force_scale,
    duration, dt, sensor_ = None, abort = None, tolerances = None, sample_every = None, threads = None,
    reacted_end = None,
))]
pub fn simulate_insertion<'py>(
    py: Python<'py>,
    robot: &PyScara,
    q0: &Bound<'py, PyAny>,
    scenarios: &Bound<'py, PyAny>,
    commands_: Vec<CommandSpec<'py>>,
    command_ids: PyReadonlyArray1<'py, i64>,
    case_keys: PyReadonlyArray1<'py, u64>,
    friction_velocity: f64,
    sensor_height: f64,
    force_scale: f64,
    duration: f64,
    dt: f64,
    sensor_: Option<SensorSpec>,
    abort: Option<(usize, f64)>,
    tolerances: Option<(f64, f64, f64)>,
    sample_every: Option<usize>,
    threads: Option<usize>,
    reacted_end: Option<(String, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let q0 = vec3(q0, "q0")?;
    let reacted_end = match reacted_end {
        None => LaneEnd::Grid,
        Some((what, s)) => match what.as_str() {
            "finish" => LaneEnd::AfterFinish(s),
            "crossing" => LaneEnd::AfterCrossing(s),
            _ => {
                return Err(parameter_error(
                    py,
                    "reacted_end[0]",
                    what,
                    "'finish' or 'crossing'",
                ));
            }
        },
    };
    let rows = rows::<N_COLUMNS>(scenarios, "scenarios")?;
    let sensor = sensor(py, sensor_)?;
    let commands = commands(py, commands_, sensor.as_ref())?;
    let ids_raw = slice1(py, &command_ids, "command_ids")?;
    let keys = slice1(py, &case_keys, "case_keys")?;
    let mut ids = Vec::with_capacity(ids_raw.len());
    for (i, &p) in ids_raw.iter().enumerate() {
        let Ok(p) = usize::try_from(p) else {
            return Err(parameter_error(py, format!("command_ids[{i}]"), p, ">= 0"));
        };
        ids.push(p);
    }
    let grid = TimeGrid::try_new(dt, duration, sample_every.unwrap_or(1)).into_py_result(py)?;
    let (n, ns) = (
        rows.len(),
        if sample_every.is_some() {
            grid.n_samples()
        } else {
            0
        },
    );
    let n_phases = commands.first().map_or(1, Command::n_phases);
    let mut outputs = InsertionOutputs::try_new(n, ns, n_phases).into_py_result(py)?;
    let model = &robot.inner;
    let computed = py.detach(|| {
        let setup = InsertionSetup {
            robot: model,
            q0,
            friction_velocity,
            sensor_height,
            force_scale,
            grid,
            commands: &commands,
            sensor,
            abort: abort.map(|(kind, level)| Abort { kind, level }),
            integrator: integrator(tolerances),
            reacted_end,
        };
        batch::install(threads, || {
            simulate_insertion_batch(&setup, &rows, &ids, keys, outputs.buffers())
        })
        .and_then(|r| r)
    });
    computed.into_py_result(py)?;
    let out = PyDict::new(py);
    let t = if ns > 0 {
        grid.sample_times()
    } else {
        Vec::new()
    };
    out.set_item("t", PyArray1::from_vec(py, t))?;
    for (field, shape, values) in outputs.into_fields() {
        let array = match values {
            FieldValues::F64(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
            FieldValues::U32(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
            FieldValues::U8(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
        };
        out.set_item(field.name, array)?;
    }
    Ok(out)
}

/// The per-case output fields of `simulate_insertion`, in order: `(name, per-case shape,
/// dtype)` each, the shape one of `"sample_vector"` (S, 3), `"sample"` (S,), `"phase_kinds"`
/// (P, len(PEAK_KINDS)), `"scalar"` ().
pub fn output_fields(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyTuple>> {
    pyo3::types::PyTuple::new(
        py,
        OUTPUT_FIELDS
            .iter()
            .map(|f| (f.name, f.per_case.name(), f.dtype.name())),
    )
}

/// The largest total normal force (N) at which the step `dt` resolves each scenario row: the
/// `force_scale` up to which `simulate_insertion`'s step check passes (`+inf` frictionless,
/// `-inf` not even without a normal force).
#[pyfunction]
#[pyo3(signature = (robot, q0, scenarios, *, friction_velocity, dt))]
pub fn resolved_force_scales<'py>(
    py: Python<'py>,
    robot: &PyScara,
    q0: &Bound<'py, PyAny>,
    scenarios: &Bound<'py, PyAny>,
    friction_velocity: f64,
    dt: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let q0 = vec3(q0, "q0")?;
    let rows = rows::<N_COLUMNS>(scenarios, "scenarios")?;
    let model = &robot.inner;
    let out = py
        .detach(|| peginsert_core::resolved_force_scales(model, q0, friction_velocity, &rows, dt))
        .into_py_result(py)?;
    Ok(PyArray1::from_vec(py, out))
}
