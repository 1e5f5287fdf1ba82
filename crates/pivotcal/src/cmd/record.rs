//! `pivotcal record SOURCE --out rec.csv`: save a live stream as a canonical CSV,
//! one line written (and flushed to the OS) per pose, so a crash or `kill -9` leaves a
//! readable file holding every pose received.

use crate::error::{CliError, CliResult};
use crate::session::{LiveArgs, LiveSession, PoseCsv};
use pivotcal_live::LiveEvent;
use std::process::ExitCode;

/// Arguments of `pivotcal record`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal record igtl://localhost:18944/StylusToTracker --out rec.csv --seconds 30\n  pivotcal record vrpn://Tracker0@localhost --out rec.csv --poses 5000\n  pivotcal record 'igtl://plus/StylusToTracker?reference=ReferenceToTracker' --out rec.csv\n\nThe file is `time,x,y,z,qw,qx,qy,qz` (poses in the reference frame when the source names a reference). Ctrl-C stops and keeps everything."
)]
pub struct Args {
    #[arg(help = super::source_help("The source"))]
    pub source: String,
    /// The CSV file to write.
    #[arg(long, value_name = "FILE")]
    pub out: String,
    /// Stop after this many poses.
    #[arg(long, value_name = "N", conflicts_with = "seconds")]
    pub poses: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Pair each tool pose with the latest pose of this OpenIGTLink device (a moving
    /// reference) and record in its frame; the same as `?reference=NAME` in the source.
    #[arg(long, value_name = "NAME")]
    pub reference: Option<String>,
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    let mut session = LiveSession::open(
        &args.source,
        &args.live,
        args.seconds,
        args.poses,
        args.reference.as_deref(),
    )?;
    let mut csv = PoseCsv::create(&args.out)?;
    if session.has_reference() {
        session.say("recording poses in the reference frame (inverse(Reference) * Tool)");
    }
    let mut written = 0u64;
    while let Some(event) = session.next() {
        if let LiveEvent::Pose(p) = &event {
            let written_ok = match p.in_reference() {
                Some(r) => csv.write(p.time, &r),
                None => csv.write(p.time, &p.pose),
            };
            written_ok?;
            written += 1;
            session.progress(written);
            if args.poses.is_some_and(|n| written >= n) {
                session.stop();
                break;
            }
        }
    }
    let summary = session.finish();
    eprintln!(
        "pivotcal: recorded {written} pose(s) to {}{}",
        args.out, summary
    );
    let target = match (args.poses, args.seconds) {
        (Some(n), _) => Some(format!("the {n} asked for (--poses)")),
        (None, Some(s)) => Some(format!("{s} s (--seconds)")),
        _ => None,
    };
    if let Some(e) = session.failure(written, target) {
        return Err(if written > 0 {
            CliError::input(format!("{e}; the {written} received are in {}", args.out))
        } else {
            e
        });
    }
    if written == 0 {
        return Err(CliError::input(format!(
            "{}: no pose received{}",
            args.source,
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    Ok(ExitCode::SUCCESS)
}
