//! `pivotcal plan`: is a recording going to be good enough, before anyone records?
//!
//! From the Cramér–Rao bound of the planned motion ([`pivotcal_core::crb::Design`]: the
//! shaft tilted uniformly over a cone about the vertical and spun about itself, the
//! tracker's translation and rotation noise), the 95% tip uncertainty any unbiased
//! estimator can reach: the largest semi-axis of the 95% ellipsoid of the bound,
//! `sqrt(chi2_3(0.95) * lambda_max(CRB))`, the same "95% radius" that `calibrate` reports
//! and `calibrate --live --until-ci` stops on. The bound falls as `1/sqrt(n)`, so the
//! poses needed follow exactly; the cone needed is found by bisection.

use super::worded;
use crate::error::{write_error, CliError, CliResult};
use pivotcal_core::plan::{plan, Answer, PlanError, Question};
use pivotcal_core::NoiseModel;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal plan`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal plan --noise 0.25 --rot-noise 0.05 --length 180 --cone 30 --target-ci 0.2\n      how many poses give a 95% tip radius of 0.2 mm with a 30 deg cone\n  pivotcal plan --noise 0.25 --length 180 --cone 20 --poses 300 --json\n      the 95% tip radius 300 poses over a 20 deg cone can reach\n  pivotcal plan --noise 0.25 --length 180 --poses 200 --target-ci 0.3\n      the smallest cone for which 200 poses reach 0.3 mm\n\nThe answer is the Cramér–Rao bound: no estimator does better. pivotcal's default reaches it within a few percent (docs/accuracy.md), except with large rotation noise on very small cones.\n\nExit codes: 0 ok, 2 bad or missing values, 3 the target cannot be reached (or the motion cannot determine the tip)."
)]
pub struct Args {
    /// Translation noise of the tracker: standard deviation per coordinate (mm, or the
    /// recording's unit).
    #[arg(long, value_name = "MM")]
    pub noise: f64,
    /// Rotation noise of the tracker: standard deviation per axis (degrees).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub rot_noise: f64,
    /// Distance from the tool's origin (its markers) to the tip.
    #[arg(long, value_name = "MM")]
    pub length: f64,
    /// Half-angle of the cone the shaft will sweep (degrees). Leave out, with both
    /// --poses and --target-ci, to ask for the smallest cone.
    #[arg(long, value_name = "DEG")]
    pub cone: Option<f64>,
    /// Spin about the shaft during the recording, each side (degrees).
    #[arg(long, value_name = "DEG", default_value_t = 180.0)]
    pub spin: f64,
    /// The 95% tip uncertainty wanted (largest semi-axis of the 95% ellipsoid).
    #[arg(long, value_name = "MM")]
    pub target_ci: Option<f64>,
    /// Poses planned.
    #[arg(long, value_name = "N")]
    pub poses: Option<usize>,
    /// The tracker's stated accuracy (RMS position error over its volume, as its maker
    /// states it): its systematic error adds a part to the tip's uncertainty that more
    /// poses do not shrink, so a target below it cannot be reached (exit 3).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub tracker_accuracy: Option<f64>,
    /// The kind of tracker the accuracy belongs to: optical (markers fitted per frame:
    /// Polaris, OptiTrack, Vicon) or electromagnetic (em: a sensor reporting its own
    /// pose: Aurora, Polhemus). It sets how fast the model's error changes across the
    /// volume; used only with --tracker-accuracy.
    #[arg(
        long,
        value_name = "KIND",
        default_value = "optical",
        requires = "tracker_accuracy"
    )]
    pub tracker_kind: pivotcal_core::accuracy::TrackerKind,
    /// Print one JSON object instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    let noise = NoiseModel::checked_from_degrees(args.noise, args.rot_noise).map_err(worded)?;
    let found = plan(&Question {
        target_ci: args.target_ci,
        poses: args.poses,
        cone_deg: args.cone,
        spin_deg: args.spin,
        tool_length: args.length,
        noise,
        tracker_accuracy: args.tracker_accuracy.map(|rms| pivotcal_core::accuracy::Accuracy {
            rms,
            kind: args.tracker_kind,
        }),
    })
    .map_err(|e| match e {
        PlanError::Input(e) => worded(e),
        PlanError::Incomplete => CliError::input(
            "plan needs --cone with --target-ci (how many poses) or with --poses (what uncertainty), or --poses with --target-ci (what cone); see pivotcal plan --help",
        ),
        other => CliError::no_calibration(other.to_string()),
    })?;
    let (poses, cone, r95, rms) = (
        found.poses,
        found.cone_deg,
        found.tip_ci95,
        found.tip_rms_bound,
    );
    let rot_at_tip = args.rot_noise.to_radians() * args.length;
    let text = if args.json {
        let j = serde_json::json!({
            "answer": found.answer.name(),
            "poses": poses,
            "cone_deg": cone,
            "spin_deg": args.spin,
            "tool_length": args.length,
            "trans_noise": args.noise,
            "rot_noise_deg": args.rot_noise,
            "rot_noise_at_tip": rot_at_tip,
            "target_ci": args.target_ci,
            "tip_ci95": r95,
            "tip_rms_bound": rms,
            "tracker_accuracy": args.tracker_accuracy,
            "tracker_kind": args.tracker_accuracy.map(|_| args.tracker_kind.name()),
            "accuracy_ci95": found.accuracy_ci95,
        });
        serde_json::to_string_pretty(&j).expect("plain values") + "\n"
    } else {
        let mut s = String::new();
        match found.answer {
            Answer::Poses => s.push_str(&format!(
                "record {poses} poses over a {cone} deg cone for a 95% tip radius of {} (bound {r95:.4})\n",
                args.target_ci.unwrap_or(f64::NAN)
            )),
            Answer::Cone => s.push_str(&format!(
                "tilt the tool over a cone of at least {cone} deg for {poses} poses to reach a 95% tip radius of {} (bound {r95:.4})\n",
                args.target_ci.unwrap_or(f64::NAN)
            )),
            Answer::Ci => s.push_str(&format!(
                "{poses} poses over a {cone} deg cone: 95% tip radius {r95:.4} at best\n"
            )),
        }
        s.push_str(&format!(
            "tip_rms_bound {rms:.4} (sqrt(trace CRB), the smallest RMS 3D tip error)\nnoise: translation {} per coordinate, rotation {} deg ({rot_at_tip:.4} at the tip, {} from the origin)\n",
            args.noise, args.rot_noise, args.length
        ));
        match (args.tracker_accuracy, found.accuracy_ci95) {
            (Some(a), Some(f)) => s.push_str(&format!(
                "tracker accuracy {a} RMS: its systematic error alone gives a 95% tip radius of {f:.4} at this cone, whatever the poses (included above)\n"
            )),
            _ => s.push_str("the tracker's systematic error is not included: give --tracker-accuracy MM\n"),
        }
        s.push_str("this is the Cramer-Rao bound: a recording that slips or moves the divot does worse; calibrate reports the real uncertainty\n");
        s
    };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))?;
    Ok(ExitCode::SUCCESS)
}
