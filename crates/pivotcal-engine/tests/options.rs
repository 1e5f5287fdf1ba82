//! The options' own checks, in the library's terms: a standard deviation, an accuracy
//! or a threshold is a positive finite number, and every other value is refused with
//! the option it belongs to, before any pose is read.

use pivotcal_core::NoiseModel;
use pivotcal_engine::{Error, OptionError, Options, Robust};

const NOT_POSITIVE: [f64; 5] = [0.0, -0.1, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];

fn refused(options: &Options) -> OptionError {
    match options.check() {
        Err(Error::Options(e)) => e,
        other => panic!("{options:?} gave {other:?}"),
    }
}

#[test]
fn a_noise_model_needs_both_deviations_positive_and_finite() {
    let good = NoiseModel {
        trans_sd: 0.1,
        rot_sd: 0.002,
    };
    let with = |noise: NoiseModel| Options {
        noise: Some(noise),
        ..Options::default()
    };
    assert!(with(good).check().is_ok());
    for bad in NOT_POSITIVE {
        for noise in [
            NoiseModel {
                trans_sd: bad,
                ..good
            },
            NoiseModel {
                rot_sd: bad,
                ..good
            },
        ] {
            let e = refused(&with(noise));
            assert!(
                matches!(e, OptionError::Noise { .. }),
                "{noise:?} refused as {e:?}"
            );
        }
    }
}

#[test]
fn a_tracker_accuracy_and_a_threshold_are_positive_and_finite() {
    for bad in NOT_POSITIVE {
        let e = refused(&Options {
            tracker_accuracy: Some(bad),
            ..Options::default()
        });
        assert!(matches!(e, OptionError::TrackerAccuracy(_)), "{bad}: {e:?}");
        let e = refused(&Options {
            threshold: Some(bad),
            robust: Robust::Ransac,
            ..Options::default()
        });
        assert!(matches!(e, OptionError::Threshold(_)), "{bad}: {e:?}");
    }
    assert!(Options {
        tracker_accuracy: Some(0.25),
        ..Options::default()
    }
    .check()
    .is_ok());
    assert!(Options {
        threshold: Some(1.0),
        robust: Robust::Ransac,
        ..Options::default()
    }
    .check()
    .is_ok());
}

#[test]
fn a_threshold_that_nothing_would_use_is_refused() {
    // The plain least squares and the multi-pivot solve have no threshold: one given
    // would look applied.
    for options in [
        Options {
            threshold: Some(1.0),
            robust: Robust::None,
            ..Options::default()
        },
        Options {
            threshold: Some(1.0),
            robust: Robust::Ransac,
            multi_pivot: true,
            ..Options::default()
        },
    ] {
        let e = refused(&options);
        assert!(matches!(e, OptionError::ThresholdUnused(_)), "{e:?}");
    }
    let e = refused(&Options {
        trim: true,
        multi_pivot: true,
        ..Options::default()
    });
    assert!(matches!(e, OptionError::TrimWithMultiPivot), "{e:?}");
}
