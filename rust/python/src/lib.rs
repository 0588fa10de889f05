//! `peginsert._core`: the Python bindings of `peginsert-core`. Glue only: extract and check the
//! arguments, release the GIL, call the core, convert back. The public API is the
//! `peginsert` package, which imports from here name by name.

mod convert;
mod errors;
mod insertion;
mod response;
mod robot;

use peginsert_core::lanes::Isa;
use peginsert_core::scenario::N_COLUMNS;
use peginsert_core::{SCENARIO_COLUMNS, SCENARIO_RULES, Scenario, Status};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::errors::IntoPyResult;

/// The scenario row's columns, in order: `(name, unit, lower, upper, lower_closed,
/// upper_closed, doc)` each; a value is allowed when finite and within the limits (`-inf` /
/// `inf`: none on that side).
#[pyfunction]
fn scenario_columns(py: Python<'_>) -> PyResult<Bound<'_, PyTuple>> {
    PyTuple::new(
        py,
        SCENARIO_COLUMNS.iter().map(|c| {
            (
                c.name,
                c.unit,
                c.lower,
                c.upper,
                c.lower_closed,
                c.upper_closed,
                c.doc,
            )
        }),
    )
}

/// The rules between columns of a row: `(column, factor, of, words, doc)` each, meaning
/// `row[column] < factor * row[of]` (column names; `words` is the limit as messages write it).
#[pyfunction]
fn scenario_rules(py: Python<'_>) -> PyResult<Bound<'_, PyTuple>> {
    PyTuple::new(
        py,
        SCENARIO_RULES.iter().map(|r| {
            (
                SCENARIO_COLUMNS[r.column].name,
                r.factor,
                SCENARIO_COLUMNS[r.of].name,
                r.words,
                r.doc,
            )
        }),
    )
}

/// Checks scenario rows `(N, 15)` as `simulate_insertion` does; raises the ParameterError it
/// would (`scenarios[i][j] (column)`).
#[pyfunction]
fn validate_scenarios(py: Python<'_>, scenarios: &Bound<'_, PyAny>) -> PyResult<()> {
    let rows = convert::rows::<N_COLUMNS>(scenarios, "scenarios")?;
    Scenario::validate_rows(&rows).into_py_result(py)
}

/// The core's words for the range of column `name` when it refuses `value` (`finite (m)` for
/// a NaN or an infinity; without a value, the range itself: `in [-0.05, 0.05] (m)`).
#[pyfunction]
#[pyo3(signature = (name, value = None))]
fn column_allowed(py: Python<'_>, name: &str, value: Option<f64>) -> PyResult<String> {
    let Some(spec) = SCENARIO_COLUMNS.iter().find(|c| c.name == name) else {
        return Err(errors::parameter_error(
            py,
            "name",
            name,
            "a scenario column's name",
        ));
    };
    Ok(value.map_or_else(|| spec.allowed(), |v| spec.allowed_for(v)))
}

/// The core's words for the range of the column a rule limits, when the column limiting it
/// holds `value`: `in [0, peg_width/2 = 0.01) (m)`; with `side = "of"`, the range of the
/// limiting column when the limited one holds `value`: `> peg_chamfer_width / 0.5 = 0.002 (m)`.
#[pyfunction]
#[pyo3(signature = (column, value, side = "column"))]
fn rule_allowed(py: Python<'_>, column: &str, value: f64, side: &str) -> PyResult<String> {
    let Some(rule) = SCENARIO_RULES
        .iter()
        .find(|r| SCENARIO_COLUMNS[r.column].name == column)
    else {
        return Err(errors::parameter_error(
            py,
            "column",
            column,
            "a column a rule limits",
        ));
    };
    match side {
        "column" => Ok(rule.allowed_when(value)),
        "of" => Ok(rule.allowed_of(value)),
        other => Err(errors::parameter_error(
            py,
            "side",
            other,
            "'column' or 'of'",
        )),
    }
}

/// The SIMD instruction set the kernels run on: "avx512", "avx2" or "portable".
#[pyfunction]
fn simd_isa() -> &'static str {
    Isa::current().name()
}

/// Selects the SIMD instruction set (clamped to what the CPU has); returns the one in effect.
/// Results are identical on every one; only speed differs.
#[pyfunction]
fn select_simd_isa(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    let isa = match name {
        "portable" => Isa::Portable,
        "avx2" => Isa::Avx2,
        "avx512" => Isa::Avx512,
        "auto" => Isa::detect(),
        other => {
            return Err(errors::parameter_error(
                py,
                "name",
                other,
                "'auto', 'avx512', 'avx2' or 'portable'",
            ));
        }
    };
    Ok(Isa::select(isa).name())
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::init(m.py())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STATUS_NAMES", Status::ALL.map(Status::name).to_vec())?;
    m.add("MAX_RATE_DT", peginsert_core::modes::MAX_RATE_DT)?;
    m.add(
        "MIN_ABS_SIN_ELBOW",
        peginsert_core::kinematics::MIN_ABS_SIN_ELBOW,
    )?;
    m.add("LANES", peginsert_core::lanes::LANES)?;
    m.add("MAX_DECAY_DT", peginsert_core::modes::MAX_DECAY_DT)?;
    m.add(
        "SCENARIO_COLUMNS",
        SCENARIO_COLUMNS.map(|c| c.name).to_vec(),
    )?;
    m.add("SCENARIO_UNITS", SCENARIO_COLUMNS.map(|c| c.unit).to_vec())?;
    m.add("PEAK_KINDS", peginsert_core::PEAK_KINDS.to_vec())?;
    m.add("OUTPUT_FIELDS", insertion::output_fields(m.py())?)?;
    m.add(
        "MIN_THRESHOLD_TO_NOISE",
        peginsert_core::sensor::MIN_THRESHOLD_TO_NOISE,
    )?;
    m.add("MAX_SENSOR_PERIOD", peginsert_core::sensor::MAX_PERIOD)?;
    m.add(
        "SENSOR_MEASURES",
        peginsert_core::sensor::Measure::ALL
            .map(peginsert_core::sensor::Measure::name)
            .to_vec(),
    )?;
    m.add("MAX_ABS_DZ", peginsert_core::scenario::MAX_ABS_DZ)?;
    m.add_class::<robot::PyScara>()?;
    m.add_function(wrap_pyfunction!(response::simulate_response, m)?)?;
    m.add_function(wrap_pyfunction!(insertion::simulate_insertion, m)?)?;
    m.add_function(wrap_pyfunction!(insertion::resolved_force_scales, m)?)?;
    m.add_function(wrap_pyfunction!(insertion::reaction_times, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_columns, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_rules, m)?)?;
    m.add_function(wrap_pyfunction!(validate_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(column_allowed, m)?)?;
    m.add_function(wrap_pyfunction!(rule_allowed, m)?)?;
    m.add_function(wrap_pyfunction!(insertion::check_sensor, m)?)?;
    m.add_function(wrap_pyfunction!(simd_isa, m)?)?;
    m.add_function(wrap_pyfunction!(select_simd_isa, m)?)?;
    Ok(())
}
