//! What every protocol must do, written once and run against each protocol's fake
//! server through `testing::FakeServer`.

mod common;

use common::*;
use nalgebra::Vector3;
use pivotcal_core::{Accumulator, Solution};
use pivotcal_live::igtl::IgtlClient;
use pivotcal_live::testing::{pivoting_poses, FakeServer};
use pivotcal_live::vrpn::VrpnClient;
use pivotcal_live::{LiveEvent, SourceSpec};
use std::time::Duration;

const TIP: [f64; 3] = [0.0, 0.0, 150.0];
const PIVOT: [f64; 3] = [10.0, 20.0, -900.0];

/// Every pose sent arrives, in order, with the sender's time; the server closing is
/// reported, and with no reconnection allowed the source gives up.
fn every_pose_then_the_close<P: FakeServer>() {
    let poses: Vec<_> = pivoting_poses(200, TIP, PIVOT)
        .into_iter()
        .enumerate()
        .map(|(i, p)| (1000.0 + i as f64 * 0.01, p))
        .collect();
    let (source, server) = P::serve(P::poses_script(&poses));
    let spec: SourceSpec = source.parse().unwrap();
    assert_eq!(spec.protocol(), P::NAME);
    assert!(spec.source::<P>().is_some());
    let got = collect(&source, test_policy(0), 10_000, Duration::from_secs(20));
    server.join().unwrap().unwrap();
    assert_eq!(
        got.poses.len(),
        poses.len(),
        "{}: {:?}",
        P::NAME,
        got.notices()
    );
    for (p, (t, _)) in got.poses.iter().zip(&poses) {
        assert!(
            (p.time - t).abs() < 1e-6,
            "{}: time {} vs {t}",
            P::NAME,
            p.time
        );
        assert_eq!(Some(p.device.as_str()), spec.tool());
    }
    let mut acc = Accumulator::new();
    got.poses.iter().for_each(|p| acc.add(&p.pose));
    let sol = Solution::from_accumulator(&acc).unwrap();
    // TRANSFORM carries float32: the tip is good to the float's precision.
    assert!(
        (sol.tip.coords - Vector3::from(TIP)).norm() < 1e-2,
        "{}",
        P::NAME
    );
    match got.events.first() {
        Some(LiveEvent::Connected { peer }) => assert!(peer.contains(P::NAME), "{peer}"),
        other => panic!("{}: {other:?}", P::NAME),
    }
    let tail: Vec<_> = got
        .events
        .iter()
        .filter(|e| !matches!(e, LiveEvent::Pose(_) | LiveEvent::Notice(_)))
        .collect();
    assert!(
        matches!(
            tail[..],
            [
                LiveEvent::Connected { .. },
                LiveEvent::Disconnected { .. },
                LiveEvent::GaveUp { .. }
            ]
        ),
        "{}: {tail:?}",
        P::NAME
    );
}

#[test]
fn igtl_every_pose_then_the_close() {
    every_pose_then_the_close::<IgtlClient>();
}

#[test]
fn vrpn_every_pose_then_the_close() {
    every_pose_then_the_close::<VrpnClient>();
}
