//! `pivotcal`: pivot (tool-tip) calibration from the command line. A thin layer over
//! `pivotcal-core` (the math) and `pivotcal-io` (the formats): parse arguments, run the
//! passes, print.

// Doc comments on the argument structs are the `--help` text, written for users
// (`igtl://HOST[:PORT][/DEVICE]`), not rustdoc links.
#![allow(rustdoc::broken_intra_doc_links)]

mod cmd;
mod error;
mod input;
mod outfile;
mod output;
mod session;
mod view;
mod web;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Tool-tip (pivot) calibration for tracked tools: calibrate, measure, simulate.
#[derive(Parser)]
#[command(name = "pivotcal", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Calibrate the tip from a pivoting recording.
    Calibrate(cmd::calibrate::Args),
    /// Turn poses into measured tip positions with a calibration.
    Digitize(cmd::digitize::Args),
    /// Write a simulated recording with known ground truth.
    Simulate(cmd::simulate::Args),
    /// Before recording: how many poses (or what cone) reach a target tip uncertainty.
    Plan(cmd::plan::Args),
    /// Is the calibration still good? A short recording in a divot against the stored
    /// tip: how far the tip moved, with its 95% interval and a verdict.
    Verify(cmd::verify::Args),
    /// Record a live OpenIGTLink or VRPN stream to a CSV, flushed pose by pose.
    /// (`calibrate --live SOURCE` and `digitize --live SOURCE` calibrate and measure
    /// live.)
    Record(cmd::record::Args),
    /// Send a calibration to 3D Slicer or a PLUS Server as an OpenIGTLink TRANSFORM.
    Send(cmd::send::Args),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("pivotcal: error: {e}");
            ExitCode::from(e.code)
        }
    }
}

fn run(cli: Cli) -> error::CliResult<ExitCode> {
    match cli.command {
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Digitize(args) => cmd::digitize::run(args),
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Plan(args) => cmd::plan::run(args),
        Command::Record(args) => cmd::record::run(args),
        Command::Send(args) => cmd::send::run(args),
        Command::Verify(args) => cmd::verify::run(args),
    }
}
