//! The checks of what a person asks of a plan ([`Question::check`]), a simulation
//! ([`Simulation::check`], [`ReferenceMotion::check`], [`PhantomRegistration::check`])
//! and of stated noise ([`NoiseModel::checked_from_degrees`]), as [`InputError`]s.

use crate::input::{
    check, degrees, finite, InputError, Param, Rule, MAX_SIMULATED_POSES, MAX_SWEEP_DEG,
};
use crate::noise::NoiseModel;
use crate::plan::{Question, MAX_CONE_DEG};
use crate::simulate::{PhantomRegistration, ReferenceMotion, Simulation};

impl NoiseModel {
    /// The noise a person states, rotation in degrees, each zero or above.
    pub fn checked_from_degrees(trans_sd: f64, rot_sd_deg: f64) -> Result<Self, InputError> {
        check(Param::Noise, trans_sd, Rule::NonNegative)?;
        check(Param::RotNoise, rot_sd_deg, Rule::NonNegative)?;
        Ok(NoiseModel::from_degrees(trans_sd, rot_sd_deg))
    }
}

impl Question {
    /// Whether a plan can take the question: positive noise, length, target and
    /// accuracy, a spin from 0 to 180 degrees, a cone above 0 up to [`MAX_CONE_DEG`],
    /// and at least 3 poses. [`crate::plan::plan`] asks it first.
    pub fn check(&self) -> Result<(), InputError> {
        check(Param::Noise, self.noise.trans_sd, Rule::Positive)?;
        check(
            Param::RotNoise,
            self.noise.rot_sd.to_degrees(),
            Rule::NonNegative,
        )?;
        check(Param::Length, self.tool_length, Rule::Positive)?;
        check(Param::Spin, self.spin_deg, degrees(0.0, 180.0, false))?;
        if let Some(c) = self.cone_deg {
            check(Param::Cone, c, degrees(0.0, MAX_CONE_DEG, true))?;
        }
        if let Some(t) = self.target_ci {
            check(Param::TargetCi, t, Rule::Positive)?;
        }
        if let Some(n) = self.poses {
            check(Param::Poses, n as f64, Rule::AtLeast(3))?;
        }
        if let Some(a) = self.tracker_accuracy {
            check(Param::TrackerAccuracy, a.rms, Rule::Positive)?;
        }
        Ok(())
    }
}

impl Simulation {
    /// Whether the simulation can be made: a cone from 0 to 90 and a spin from 0 to 180
    /// degrees, noise zero or above, a slip fraction from 0 to 1, at most
    /// [`MAX_SIMULATED_POSES`] poses and a finite tip and pivot.
    pub fn check(&self) -> Result<(), InputError> {
        check(
            Param::Poses,
            self.poses as f64,
            Rule::AtMost(MAX_SIMULATED_POSES),
        )?;
        check(Param::Cone, self.cone_deg, degrees(0.0, 90.0, false))?;
        check(Param::Spin, self.spin_deg, degrees(0.0, 180.0, false))?;
        check(Param::Noise, self.noise, Rule::NonNegative)?;
        check(Param::RotNoise, self.rot_noise_deg, Rule::NonNegative)?;
        let fraction = Rule::Between {
            low: 0.0,
            high: 1.0,
            low_open: false,
            unit: "",
        };
        check(Param::Outliers, self.outlier_fraction, fraction)?;
        finite(Param::Tip, &self.tip)?;
        finite(Param::Pivot, &self.pivot)
    }
}

impl ReferenceMotion {
    /// Whether the reference's motion can be simulated: a finite drift and a jitter
    /// zero or above.
    pub fn check(&self) -> Result<(), InputError> {
        finite(
            Param::ReferenceMotion,
            &[self.translation, self.rotation_deg],
        )?;
        check(Param::ReferenceJitter, self.noise, Rule::NonNegative)?;
        check(
            Param::ReferenceJitter,
            self.rot_noise_deg,
            Rule::NonNegative,
        )
    }
}

impl PhantomRegistration {
    /// Whether the registration can be simulated: at least one divot, a spacing zero or
    /// above, at least one frame in each divot, a sweep of at most [`MAX_SWEEP_DEG`],
    /// noise zero or above and a finite tip and first divot.
    pub fn check(&self) -> Result<(), InputError> {
        check(Param::Divots, self.divots as f64, Rule::AtLeast(1))?;
        check(Param::DivotSpacing, self.spacing.0, Rule::NonNegative)?;
        check(Param::Dwell, self.dwell.0 as f64, Rule::AtLeast(1))?;
        check(
            Param::Sweep,
            self.sweep_deg.1,
            degrees(0.0, MAX_SWEEP_DEG, false),
        )?;
        check(Param::Noise, self.noise, Rule::NonNegative)?;
        check(Param::RotNoise, self.rot_noise_deg, Rule::NonNegative)?;
        finite(Param::Tip, &self.tip)?;
        finite(Param::Pivot, &self.first_divot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A change to a valid question or simulation, the parameter it makes bad, and the
    /// message.
    type Case<T, V> = (fn(&mut T), Param, V, &'static str);

    fn question() -> Question {
        Question {
            target_ci: Some(0.2),
            poses: None,
            cone_deg: Some(30.0),
            spin_deg: 180.0,
            tool_length: 180.0,
            noise: NoiseModel::from_degrees(0.25, 0.05),
            tracker_accuracy: None,
        }
    }

    /// Each bad value is refused naming its parameter, with the value as given and the
    /// rule in words; the values at the edges are taken.
    #[test]
    fn a_plan_refuses_each_bad_value_by_name() {
        assert_eq!(question().check(), Ok(()));
        let cases: [Case<Question, f64>; 7] = [
            (
                |q| q.noise.trans_sd = 0.0,
                Param::Noise,
                0.0,
                "0: must be a positive number",
            ),
            (
                |q| q.tool_length = f64::NAN,
                Param::Length,
                f64::NAN,
                "NaN: must be a positive number",
            ),
            (
                |q| q.spin_deg = 181.0,
                Param::Spin,
                181.0,
                "181: must be between 0 and 180 degrees",
            ),
            (
                |q| q.cone_deg = Some(0.0),
                Param::Cone,
                0.0,
                "0: must be above 0 and at most 80 degrees",
            ),
            (
                |q| q.target_ci = Some(-1.0),
                Param::TargetCi,
                -1.0,
                "-1: must be a positive number",
            ),
            (
                |q| q.poses = Some(2),
                Param::Poses,
                2.0,
                "2: must be at least 3",
            ),
            (
                |q| q.tracker_accuracy = Some(crate::accuracy::Accuracy::optical(f64::INFINITY)),
                Param::TrackerAccuracy,
                f64::INFINITY,
                "inf: must be a positive number",
            ),
        ];
        for (change, param, value, shown) in cases {
            let mut q = question();
            change(&mut q);
            let e = q.check().unwrap_err();
            assert_eq!(e.param, param);
            assert!(
                e.value == value || (e.value.is_nan() && value.is_nan()),
                "{e:?}"
            );
            assert_eq!(e.to_string(), shown);
        }
        let mut q = question();
        q.spin_deg = 0.0;
        q.cone_deg = Some(MAX_CONE_DEG);
        q.poses = Some(3);
        assert_eq!(q.check(), Ok(()));
    }

    #[test]
    fn a_plan_asks_the_checks_first() {
        let mut q = question();
        q.tool_length = -5.0;
        match crate::plan::plan(&q) {
            Err(crate::plan::PlanError::Input(e)) => assert_eq!(e.param, Param::Length),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_simulation_refuses_each_bad_value_by_name() {
        assert_eq!(Simulation::default().check(), Ok(()));
        let cases: [Case<Simulation, ()>; 7] = [
            (
                |s| s.cone_deg = 91.0,
                Param::Cone,
                (),
                "91: must be between 0 and 90 degrees",
            ),
            (
                |s| s.spin_deg = -1.0,
                Param::Spin,
                (),
                "-1: must be between 0 and 180 degrees",
            ),
            (
                |s| s.noise = -0.1,
                Param::Noise,
                (),
                "-0.1: must be zero or a positive number",
            ),
            (
                |s| s.rot_noise_deg = f64::NAN,
                Param::RotNoise,
                (),
                "NaN: must be zero or a positive number",
            ),
            (
                |s| s.outlier_fraction = 1.5,
                Param::Outliers,
                (),
                "1.5: must be between 0 and 1",
            ),
            (
                |s| s.tip[2] = f64::INFINITY,
                Param::Tip,
                (),
                "inf: must be finite numbers",
            ),
            (
                |s| s.poses = MAX_SIMULATED_POSES + 1,
                Param::Poses,
                (),
                "100000001: must be at most 100000000",
            ),
        ];
        for (change, param, (), shown) in cases {
            let mut s = Simulation::default();
            change(&mut s);
            let e = s.check().unwrap_err();
            assert_eq!((e.param, e.to_string().as_str()), (param, shown));
        }
        let edges = Simulation {
            cone_deg: 90.0,
            spin_deg: 0.0,
            noise: 0.0,
            outlier_fraction: 1.0,
            ..Simulation::default()
        };
        assert_eq!(edges.check(), Ok(()));
    }

    #[test]
    fn a_phantom_and_a_reference_motion_refuse_bad_values() {
        assert_eq!(PhantomRegistration::default().check(), Ok(()));
        let zero = PhantomRegistration {
            divots: 0,
            ..PhantomRegistration::default()
        };
        assert_eq!(zero.check().unwrap_err().param, Param::Divots);
        let wide = PhantomRegistration {
            sweep_deg: (10.0, 121.0),
            ..PhantomRegistration::default()
        };
        assert_eq!(
            wide.check().unwrap_err().to_string(),
            "121: must be between 0 and 120 degrees"
        );
        assert_eq!(ReferenceMotion::default().check(), Ok(()));
        let jitter = ReferenceMotion {
            noise: -1.0,
            ..ReferenceMotion::default()
        };
        assert_eq!(jitter.check().unwrap_err().param, Param::ReferenceJitter);
    }

    #[test]
    fn stated_noise_is_checked_in_degrees() {
        let e = NoiseModel::checked_from_degrees(0.2, -0.05).unwrap_err();
        assert_eq!((e.param, e.value), (Param::RotNoise, -0.05));
        assert!(NoiseModel::checked_from_degrees(0.0, 0.0).is_ok());
    }
}
