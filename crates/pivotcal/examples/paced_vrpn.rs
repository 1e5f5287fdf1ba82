//! A VRPN tracker at a fixed rate, for `bench/views.py`: a simulated hand pivoting
//! (pivotcal-trackersim's default scenario, an optical tool seen with marker noise),
//! served to one client over VRPN's TCP connection at `RATE` reports a second, on a
//! fixed schedule as a tracker sends them.
//!
//! `cargo run --release -p pivotcal --example paced_vrpn -- POSES RATE` prints the port
//! on the first line of stdout, then serves one client and exits when the poses are
//! sent or the client has gone.
use std::io::Write;
use std::net::TcpListener;

fn main() {
    let mut args = std::env::args().skip(1);
    let usage = "usage: paced_vrpn POSES RATE_HZ";
    let poses: usize = args.next().and_then(|a| a.parse().ok()).expect(usage);
    let rate: f64 = args.next().and_then(|a| a.parse().ok()).expect(usage);
    let rec = pivotcal_trackersim::Scenario {
        poses,
        seed: 11,
        ..pivotcal_trackersim::Scenario::default()
    }
    .generate();
    let reports = pivotcal_live::testing::pos_quat_reports(
        rec.tool.iter().flatten().map(|p| (p.time, p.r, p.t)),
    );
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind loopback");
    let port = listener.local_addr().expect("address").port();
    println!("{port}");
    std::io::stdout().flush().expect("stdout");
    let script = pivotcal_live::testing::VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram: 1,
        decoys: false,
        cut_after: None,
    };
    match pivotcal_live::testing::serve_vrpn_paced(listener, script, rate).join() {
        Ok(Ok(sent)) => eprintln!("paced_vrpn: sent {sent} reports"),
        Ok(Err(e)) => {
            eprintln!("paced_vrpn: {e}");
            std::process::exit(1)
        }
        Err(_) => std::process::exit(1),
    }
}
