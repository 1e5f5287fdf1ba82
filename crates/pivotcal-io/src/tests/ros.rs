//! The `ros` reader: `rostopic echo -p` CSV of `PoseStamped` and `TransformStamped`.

use super::*;

#[test]
fn ros_pose_stamped_and_transform_stamped() {
    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,\
         field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n\
         1700000000123456789,0,1700000000100000000,world,0.0105,-0.003,-1.5,0.0,0.0,{S},{S}\n\
         1700000000223456789,1,0,world,0.0105,-0.003,-1.5,1.0,0.0,0.0,0.0\n"
    );
    let f = fixture("pose.csv", text.as_bytes());
    let rec = open(&f, &opts()).unwrap();
    assert_eq!(rec.info().format, Format::ROS);
    assert_eq!(rec.info().units.as_deref(), Some("m"));
    let r = all(&rec).unwrap();
    assert_pose(&r[0], RZ90, [0.0105, -0.003, -1.5]);
    assert_pose(&r[1], RX180, [0.0105, -0.003, -1.5]);
    // Header stamp first; %time where the stamp is zero.
    assert!((r[0].time.unwrap() - 1_700_000_000.1).abs() < 1e-6);
    assert!((r[1].time.unwrap() - 1_700_000_000.223_456_8).abs() < 1e-6);

    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.child_frame_id,field.transform.translation.x,\
         field.transform.translation.y,field.transform.translation.z,field.transform.rotation.x,field.transform.rotation.y,\
         field.transform.rotation.z,field.transform.rotation.w\n\
         1700000000123456789,7,1700000000100000000,world,stylus,1,2,3,0,0,{S},{S}\n"
    );
    let f = fixture("tf.csv", text.as_bytes());
    let r = all(&open(&f, &opts()).unwrap()).unwrap();
    assert_pose(&r[0], RZ90, [1.0, 2.0, 3.0]);

    let f = fixture("odd.csv", b"%time,field.header.seq,field.data\n1,2,3\n");
    let e = open(&f, &opts()).unwrap_err();
    assert!(
        matches!(&e, ReadError::Header { line: Some(1), problem, .. } if problem.contains("no pose fields")),
        "{e:?}"
    );
}

/// A ROS CSV whose cells are quoted (as a spreadsheet re-saving it writes them): the
/// time is still the header stamp, and `%time` only where the stamp is zero.
#[test]
fn ros_quoted_cells_take_the_stamp_and_fall_back_to_time_only_at_zero() {
    let q = |s: &str| format!("\"{s}\"");
    let row = |time: &str, stamp: &str| {
        [time, "0", stamp, "world", "1", "2", "3", "0", "0", "0", "1"]
            .map(q)
            .join(",")
    };
    let text = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,\
         field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n\
         {}\n{}\n",
        row("2000000000", "1000000000"),
        row("5000000000", "0"),
    );
    let f = fixture("quoted.csv", text.as_bytes());
    let rec = open(&f, &ReadOptions::default()).unwrap();
    assert_eq!(rec.info().format, Format::ROS);
    let r = all(&rec).unwrap();
    assert_eq!(r.len(), 2);
    assert_pose(&r[0], I3, [1.0, 2.0, 3.0]);
    // Nanoseconds: the stamp 1e9 ns is 1 s; the second row's zero stamp gives %time, 5 s.
    assert_eq!(r[0].time, Some(1.0));
    assert_eq!(r[1].time, Some(5.0));
}
