//! `peginsert._core.Scara`: the immutable robot model. The package subclasses it as
//! `peginsert.Scara` to add TOML loading; everything numerical is here, in the core.

use std::f64::consts::PI;
use std::hash::{Hash, Hasher};

use numpy::PyArray1;
use numpy::PyArray2;
use peginsert_core::modes::ExtraImpedance;
use peginsert_core::{Scara, ScaraParams};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{mat3, vec3, vector};
use crate::errors::IntoPyResult;

/// The robot model (see `python/peginsert/_core.pyi` for the documented signature).
#[pyclass(frozen, subclass, eq, module = "peginsert._core", name = "Scara")]
#[derive(PartialEq)]
pub struct PyScara {
    pub inner: Scara,
    pub name: String,
}

type Limits = [(f64, f64); 3];
type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl PyScara {
    #[new]
    #[pyo3(signature = (
        *,
        link_lengths,
        masses,
        com_distances,
        inertias,
        servo_stiffness,
        servo_damping,
        servo_integral = (0.0, 0.0, 0.0),
        coulomb_friction = (0.0, 0.0, 0.0),
        viscous_friction = (0.0, 0.0, 0.0),
        friction_velocity = 0.01,
        joint_limits = [(-PI, PI); 3],
        quill_mass = 2.0,
        quill_stiffness = 2.0e6,
        quill_damping = 2800.0,
        quill_full_speed = 0.5,
        quill_acceleration = 10.0,
        name = "custom".to_owned(),
    ))]
    fn new(
        py: Python<'_>,
        link_lengths: (f64, f64),
        masses: (f64, f64, f64),
        com_distances: (f64, f64),
        inertias: (f64, f64, f64),
        servo_stiffness: (f64, f64, f64),
        servo_damping: (f64, f64, f64),
        servo_integral: (f64, f64, f64),
        coulomb_friction: (f64, f64, f64),
        viscous_friction: (f64, f64, f64),
        friction_velocity: f64,
        joint_limits: Limits,
        quill_mass: f64,
        quill_stiffness: f64,
        quill_damping: f64,
        quill_full_speed: f64,
        quill_acceleration: f64,
        name: String,
    ) -> PyResult<Self> {
        let params = ScaraParams {
            link_lengths: link_lengths.into(),
            masses: masses.into(),
            com_distances: com_distances.into(),
            inertias: inertias.into(),
            servo_stiffness: servo_stiffness.into(),
            servo_damping: servo_damping.into(),
            servo_integral: servo_integral.into(),
            coulomb_friction: coulomb_friction.into(),
            viscous_friction: viscous_friction.into(),
            friction_velocity,
            joint_limits: joint_limits.map(|(lo, hi)| [lo, hi]),
            quill_mass,
            quill_stiffness,
            quill_damping,
            quill_full_speed,
            quill_acceleration,
        };
        Ok(Self {
            inner: Scara::try_new(params).into_py_result(py)?,
            name,
        })
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }
    #[getter]
    fn link_lengths(&self) -> (f64, f64) {
        self.inner.params().link_lengths.into()
    }
    #[getter]
    fn masses(&self) -> (f64, f64, f64) {
        self.inner.params().masses.into()
    }
    #[getter]
    fn com_distances(&self) -> (f64, f64) {
        self.inner.params().com_distances.into()
    }
    #[getter]
    fn inertias(&self) -> (f64, f64, f64) {
        self.inner.params().inertias.into()
    }
    #[getter]
    fn servo_stiffness(&self) -> (f64, f64, f64) {
        self.inner.params().servo_stiffness.into()
    }
    #[getter]
    fn servo_damping(&self) -> (f64, f64, f64) {
        self.inner.params().servo_damping.into()
    }
    #[getter]
    fn servo_integral(&self) -> (f64, f64, f64) {
        self.inner.params().servo_integral.into()
    }
    #[getter]
    fn coulomb_friction(&self) -> (f64, f64, f64) {
        self.inner.params().coulomb_friction.into()
    }
    #[getter]
    fn viscous_friction(&self) -> (f64, f64, f64) {
        self.inner.params().viscous_friction.into()
    }
    #[getter]
    fn friction_velocity(&self) -> f64 {
        self.inner.params().friction_velocity
    }
    /// A tuple of three `(lower, upper)` pairs, like every other tuple-valued getter (an array
    /// would convert to a list).
    #[getter]
    fn joint_limits(&self) -> ((f64, f64), (f64, f64), (f64, f64)) {
        let [a, b, c] = self.inner.params().joint_limits.map(|[lo, hi]| (lo, hi));
        (a, b, c)
    }
    #[getter]
    fn quill_mass(&self) -> f64 {
        self.inner.params().quill_mass
    }
    #[getter]
    fn quill_stiffness(&self) -> f64 {
        self.inner.params().quill_stiffness
    }
    #[getter]
    fn quill_damping(&self) -> f64 {
        self.inner.params().quill_damping
    }
    #[getter]
    fn quill_full_speed(&self) -> f64 {
        self.inner.params().quill_full_speed
    }
    #[getter]
    fn quill_acceleration(&self) -> f64 {
        self.inner.params().quill_acceleration
    }

    /// Every constructor argument, by name.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("name", self.name())?;
        d.set_item("link_lengths", self.link_lengths())?;
        d.set_item("masses", self.masses())?;
        d.set_item("com_distances", self.com_distances())?;
        d.set_item("inertias", self.inertias())?;
        d.set_item("servo_stiffness", self.servo_stiffness())?;
        d.set_item("servo_damping", self.servo_damping())?;
        d.set_item("servo_integral", self.servo_integral())?;
        d.set_item("coulomb_friction", self.coulomb_friction())?;
        d.set_item("viscous_friction", self.viscous_friction())?;
        d.set_item("friction_velocity", self.friction_velocity())?;
        d.set_item("joint_limits", self.joint_limits())?;
        d.set_item("quill_mass", self.quill_mass())?;
        d.set_item("quill_stiffness", self.quill_stiffness())?;
        d.set_item("quill_damping", self.quill_damping())?;
        d.set_item("quill_full_speed", self.quill_full_speed())?;
        d.set_item("quill_acceleration", self.quill_acceleration())?;
        Ok(d)
    }

    fn __hash__(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.name.hash(&mut h);
        format!("{:?}", self.inner.params()).hash(&mut h);
        h.finish()
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let this = slf.get();
        let class = slf.get_type().qualname()?;
        let p = this.inner.params();
        Ok(format!(
            "{class}(name={:?}, link_lengths={:?}, masses={:?}, com_distances={:?}, inertias={:?}, \
             servo_stiffness={:?}, servo_damping={:?}, ...)",
            this.name,
            p.link_lengths,
            p.masses,
            p.com_distances,
            p.inertias,
            p.servo_stiffness,
            p.servo_damping
        ))
    }

    /// Raises ParameterError unless `q` is finite and inside the joint limits.
    #[pyo3(signature = (q, field = "q"))]
    fn check_pose(&self, q: &Bound<'_, PyAny>, field: &str) -> PyResult<()> {
        self.inner
            .check_pose(format_args!("{field}"), vec3(q, field)?)
            .into_py_result(q.py())
    }

    /// Tool pose `(x, y, phi)` in the base frame.
    fn forward_kinematics<'py>(
        &self,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(vector(q.py(), &self.inner.tool_pose_base(vec3(q, "q")?)))
    }

    /// `J_H(q)`, rows `(x_H, y_H, phi)`.
    fn jacobian_hand<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat3(q.py(), self.inner.jacobian_hand(vec3(q, "q")?)))
    }

    /// `J_0(q)`, rows `(x, y, phi)` in the base frame.
    fn jacobian_base<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat3(q.py(), self.inner.jacobian_base(vec3(q, "q")?)))
    }

    /// `M(q)`.
    fn mass_matrix<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat3(q.py(), self.inner.mass_matrix(vec3(q, "q")?)))
    }

    /// `V(q, qd)`.
    fn bias_torques<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(vector(
            q.py(),
            &self.inner.bias_torques(vec3(q, "q")?, vec3(qd, "qd")?),
        ))
    }

    /// `C(q, qd)` with `C qd = V`.
    fn coriolis_matrix<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat3(
            q.py(),
            self.inner.coriolis_matrix(vec3(q, "q")?, vec3(qd, "qd")?),
        ))
    }

    /// Joint accelerations under the servo holding `q0`.
    #[pyo3(signature = (q, qd, q0, tau_ext, integral = None))]
    fn joint_acceleration<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        q0: &Bound<'py, PyAny>,
        tau_ext: &Bound<'py, PyAny>,
        integral: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let e = integral
            .map(|e| vec3(e, "integral"))
            .transpose()?
            .unwrap_or([0.0; 3]);
        let a = self.inner.joint_acceleration(
            vec3(q, "q")?,
            vec3(qd, "qd")?,
            e,
            vec3(q0, "q0")?,
            vec3(tau_ext, "tau_ext")?,
        );
        Ok(vector(q.py(), &a))
    }

    /// `C_H = J_H Kp^-1 J_H^T`.
    fn compliance_hand<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat3(q.py(), self.inner.compliance_hand(vec3(q, "q")?)))
    }

    /// `K_H = C_H^-1`; raises SingularPoseError near the elbow singularity.
    fn stiffness_hand<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let py = q.py();
        Ok(mat3(
            py,
            self.inner
                .try_stiffness_hand(vec3(q, "q")?)
                .into_py_result(py)?,
        ))
    }

    /// Undamped natural frequencies (Hz, ascending).
    fn natural_frequencies<'py>(
        &self,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(vector(
            q.py(),
            &self.inner.natural_frequencies(vec3(q, "q")?),
        ))
    }

    /// `(frequencies_hz, damping_ratios)`.
    fn natural_modes<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Pair<'py>> {
        let (f, z) = self.inner.natural_modes(vec3(q, "q")?);
        Ok((vector(q.py(), &f), vector(q.py(), &z)))
    }

    /// Largest |eigenvalue| of the linearised state matrix (rad/s).
    fn fastest_rate(&self, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self
            .inner
            .fastest_rate(vec3(q, "q")?, &ExtraImpedance::default()))
    }
}
