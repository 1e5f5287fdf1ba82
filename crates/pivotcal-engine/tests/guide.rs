//! The tilt map of a live session against hand-computed values: shafts tilted by known
//! angles in known directions land at Lambert's equal-area radius
//! `sin(theta / 2) / sin(edge / 2)` on the disc, whose edge is the largest tilt and a
//! fifth more in steps of 15 degrees, between 30 and 90.

use nalgebra::{Rotation3, Vector3};
use pivotcal_engine::guide::{tilt_map, Side};

/// The rotation that tilts the tool's `+z` by `theta_deg` towards the tracker's
/// `cos(phi) x + sin(phi) y`.
fn tilted(theta_deg: f64, phi_deg: f64) -> nalgebra::Matrix3<f64> {
    let phi = phi_deg.to_radians();
    let axis = Vector3::z().cross(&Vector3::new(phi.cos(), phi.sin(), 0.0));
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), theta_deg.to_radians())
        .into_inner()
}

fn lambert(theta_deg: f64, edge_deg: f64) -> f64 {
    (theta_deg.to_radians() / 2.0).sin() / (edge_deg.to_radians() / 2.0).sin()
}

/// A shaft upright, and four tilted by `tilt` towards right, up, left and down: the
/// mean is upright, the map spans right and up, and each point sits at its direction
/// and Lambert radius.
#[test]
fn tilts_land_at_their_lambert_radius() {
    // The tip below the origin along -z: the shaft (tip to tool) is +z in the tool.
    let tip = Vector3::new(0.0, 0.0, -150.0);
    for (tilt, edge) in [(20.0, 30.0), (40.0, 60.0), (10.0, 30.0), (70.0, 90.0)] {
        let rotations: Vec<_> = [None, Some(0.0), Some(90.0), Some(180.0), Some(270.0)]
            .iter()
            .map(|phi| phi.map_or(nalgebra::Matrix3::identity(), |p| tilted(tilt, p)))
            .collect();
        let map = tilt_map(&rotations, &tip).expect("a map");
        assert!((map.mean_direction - Vector3::z()).norm() < 1e-12);
        assert_eq!((map.horizontal, map.vertical), (Side::Right, Side::Up));
        assert!(
            (map.max_tilt_deg - tilt).abs() < 1e-9,
            "{}",
            map.max_tilt_deg
        );
        assert_eq!(map.edge_deg, edge, "tilt {tilt}");
        let r = lambert(tilt, edge);
        let expected = [[0.0, 0.0], [r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]];
        assert_eq!(map.points.len(), 5);
        for (p, e) in map.points.iter().zip(expected) {
            assert!(
                (p[0] - e[0]).abs() < 1e-9 && (p[1] - e[1]).abs() < 1e-9,
                "tilt {tilt}: {p:?} {e:?}"
            );
        }
    }
    // A tip at the tool's origin has no shaft: no map.
    assert!(tilt_map(&[nalgebra::Matrix3::identity()], &Vector3::zeros()).is_none());
}

/// Tilts beyond the hemisphere's edge are left off the disc: of an upright shaft,
/// two tilted 60 deg (right, left) and two tilted 100 deg (up, down), the mean is
/// upright, the edge is 90 deg, and the two beyond it are not drawn.
#[test]
fn tilts_beyond_the_edge_are_left_out() {
    let tip = Vector3::new(0.0, 0.0, -150.0);
    let rotations = vec![
        nalgebra::Matrix3::identity(),
        tilted(60.0, 0.0),
        tilted(60.0, 180.0),
        tilted(100.0, 90.0),
        tilted(100.0, 270.0),
    ];
    let map = tilt_map(&rotations, &tip).expect("a map");
    assert!((map.mean_direction - Vector3::z()).norm() < 1e-12);
    assert!((map.max_tilt_deg - 100.0).abs() < 1e-9);
    assert_eq!(map.edge_deg, 90.0);
    let r = lambert(60.0, 90.0);
    let expected = [[0.0, 0.0], [r, 0.0], [-r, 0.0]];
    assert_eq!(map.points.len(), 3, "{:?}", map.points);
    for (p, e) in map.points.iter().zip(expected) {
        assert!(
            (p[0] - e[0]).abs() < 1e-9 && (p[1] - e[1]).abs() < 1e-9,
            "{p:?}"
        );
    }
}
