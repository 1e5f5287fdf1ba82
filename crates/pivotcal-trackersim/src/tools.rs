//! Tool geometries: marker positions and tips in the tool frame, in mm, shaped like the
//! tools that pivot calibration is used with. The marker layouts matter: their spread
//! against the tip distance sets how marker noise becomes tip error.

use nalgebra::Vector3;

/// A tracked tool: its markers and its tip, both in the tool frame (mm).
#[derive(Clone, Debug)]
pub struct Tool {
    /// A short name for messages and file headers.
    pub name: &'static str,
    /// Marker centres in the tool frame (empty for an electromagnetic sensor).
    pub markers: Vec<Vector3<f64>>,
    /// The tip in the tool frame.
    pub tip: Vector3<f64>,
    /// A direction in the tool frame that should face the camera (the normal of the
    /// marker plate), so that the simulated hand keeps the markers visible.
    pub facing: Vector3<f64>,
}

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

/// A four-marker passive stylus laid out like NDI's 8700340 probe: markers on a plate
/// (the tool's x = 0 plane) 50-90 mm apart, the origin at the first marker, the tip
/// about 160 mm down the shaft with the small sideways offset real probes have.
pub fn ndi_stylus() -> Tool {
    Tool {
        name: "Stylus",
        markers: vec![
            v(0.0, 0.0, 0.0),
            v(0.0, 28.59, 41.02),
            v(0.0, 0.0, 88.0),
            v(0.0, -44.32, 40.45),
        ],
        tip: v(-18.2, 0.6, -158.4),
        facing: Vector3::x(),
    }
}

/// A three-marker rigid body such as Motive builds for a hand-held wand or pointer: an
/// asymmetric triangle (sides 45-80 mm, not collinear, so the spin about the shaft is
/// measurable) with the tip 150 mm from the origin.
pub fn optitrack_wand() -> Tool {
    Tool {
        name: "Wand",
        markers: vec![v(0.0, -22.0, 0.0), v(0.0, 30.0, 12.0), v(0.0, 4.0, 70.0)],
        tip: v(0.0, 2.0, -150.0),
        facing: Vector3::x(),
    }
}

/// A five-marker active probe: markers on a slightly bent plate 40-90 mm apart, tip at
/// 175 mm.
pub fn five_marker() -> Tool {
    Tool {
        name: "Probe5",
        markers: vec![
            v(0.0, 0.0, 0.0),
            v(2.0, 35.0, 20.0),
            v(-3.0, -30.0, 35.0),
            v(4.0, 15.0, 70.0),
            v(0.0, -20.0, 85.0),
        ],
        tip: v(-5.0, 0.0, -175.0),
        facing: Vector3::x(),
    }
}

/// A six-marker rigid body with markers out of one plane (a cluster on short posts),
/// the tip 180 mm from the origin.
pub fn six_marker() -> Tool {
    Tool {
        name: "Body6",
        markers: vec![
            v(0.0, 0.0, 0.0),
            v(10.0, 40.0, 15.0),
            v(-8.0, -35.0, 25.0),
            v(15.0, 25.0, 60.0),
            v(-12.0, -20.0, 70.0),
            v(5.0, 0.0, 95.0),
        ],
        tip: v(0.0, 3.0, -180.0),
        facing: Vector3::x(),
    }
}

/// A four-marker reference frame (dynamic reference base) like NDI's 8700339: markers
/// 50-100 mm apart on a plate, clamped to the patient or phantom. It has no tip.
pub fn reference_frame() -> Tool {
    Tool {
        name: "Reference",
        markers: vec![
            v(0.0, 0.0, 0.0),
            v(0.0, 0.0, 50.0),
            v(0.0, 100.0, 0.0),
            v(0.0, 40.0, 90.0),
        ],
        tip: Vector3::zeros(),
        facing: Vector3::x(),
    }
}

/// A 6DOF electromagnetic sensor coil in a pointer: the sensor origin in the handle,
/// the tip 160 mm away along the shaft with a small offset.
pub fn em_pointer() -> Tool {
    Tool {
        name: "Pointer",
        markers: Vec::new(),
        tip: v(1.5, -0.8, -160.0),
        facing: Vector3::x(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometries_are_as_documented() {
        for tool in [ndi_stylus(), optitrack_wand(), five_marker(), six_marker()] {
            let n = tool.markers.len();
            assert!((3..=6).contains(&n), "{}", tool.name);
            let tip = tool.tip.norm();
            assert!((145.0..=185.0).contains(&tip), "{} tip {tip}", tool.name);
            for i in 0..n {
                for j in i + 1..n {
                    let d = (tool.markers[i] - tool.markers[j]).norm();
                    assert!((20.0..=100.0).contains(&d), "{} {i}-{j}: {d}", tool.name);
                }
            }
            // Not collinear: the spin about the shaft is determined.
            let a = tool.markers[1] - tool.markers[0];
            let b = tool.markers[2] - tool.markers[0];
            assert!(a.cross(&b).norm() > 100.0, "{}", tool.name);
        }
    }
}
