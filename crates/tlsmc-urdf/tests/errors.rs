//! Each rule a URDF can break gives an error naming the file, the element and the rule.

use tlsmc_urdf::{parse_str, Options};

/// A 2-joint arm with a two-finger gripper; `extra` goes inside <robot>, `patch` edits the text.
fn robot(patch: &[(&str, &str)], extra: &str) -> String {
    let mut s = format!(
        r#"<robot name="r">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="2" lower="-1" upper="1"/>
  </joint>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="2" lower="-1" upper="1"/>
  </joint>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="f1" type="prismatic">
    <parent link="l2"/><child link="finger1"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="2" lower="0" upper="0.04"/>
  </joint>
  <link name="finger1"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="f2" type="prismatic">
    <parent link="l2"/><child link="finger2"/><axis xyz="0 -1 0"/>
    <limit effort="10" velocity="2" lower="0" upper="0.04"/>
    <mimic joint="f1"/>
  </joint>
  <link name="finger2"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  {extra}
</robot>"#
    );
    for (from, to) in patch {
        assert!(s.contains(from), "patch target {from}");
        s = s.replacen(from, to, 1);
    }
    s
}

fn tip(t: &str) -> Options {
    Options {
        tip: Some(t.into()),
        ..Options::default()
    }
}

fn error(xml: &str, options: &Options) -> String {
    parse_str(xml, "arm.urdf", options).unwrap_err().to_string()
}

#[test]
fn the_base_file_loads() {
    let spec = parse_str(&robot(&[], ""), "arm.urdf", &tip("l2")).unwrap();
    assert_eq!(spec.joint_names(), ["j1", "j2"]);
}

#[test]
fn a_branching_tree_needs_a_tip() {
    assert_eq!(
        error(&robot(&[], ""), &Options::default()),
        "arm.urdf: link `l2`: the tree branches here (joints f1, f2): give `tip` to choose the chain"
    );
}

#[test]
fn each_broken_rule_is_named() {
    let cases: Vec<(String, Options, &str)> = vec![
        (robot(&[(r#"type="revolute""#, r#"type="ball""#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): unknown joint type \"ball\" (revolute, continuous, prismatic or fixed)"),
        (robot(&[(r#"type="revolute""#, r#"type="floating""#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): type \"floating\" is not supported: only a fixed-base serial chain (revolute, continuous, prismatic, fixed)"),
        (robot(&[(r#"type="revolute""#, r#"type="planar""#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): type \"planar\" is not supported: only a fixed-base serial chain (revolute, continuous, prismatic, fixed)"),
        (robot(&[(r#"<mass value="1"/>"#, r#"<mass value="-2"/>"#)], ""), tip("l2"), "arm.urdf: link `l1` (line 7): mass = -2: must be finite and ≥ 0"),
        (robot(&[(r#"ixx="0.1" ixy="0""#, r#"ixx="0.1" ixy="0.5""#)], ""), tip("l2"), "arm.urdf: link `l1` (line 7): inertia is not positive semi-definite (smallest eigenvalue -4e-1); zero is allowed for a point mass"),
        (robot(&[], r#"<joint name="j3" type="fixed"><parent link="base"/><child link="l2"/></joint>"#), tip("l2"), "arm.urdf: joint `j3` (line 24): link `l2` already has parent joint `j2`: not a tree"),
        (robot(&[], r#"<link name="loose"/>"#), tip("l2"), "arm.urdf: robot: must have exactly one root link (one without a parent joint), found: base, loose"),
        (robot(&[], ""), tip("finger2"), "arm.urdf: joint `f2` (line 18): mimics `f1`: mimic joints on the chain are not supported (lock it or choose another tip)"),
        (robot(&[], ""), tip("nowhere"), "arm.urdf: tip link `nowhere`: is not a link of this robot"),
        (robot(&[], ""), Options { base: Some("l2".into()), tip: Some("l1".into()), ..Options::default() }, "arm.urdf: tip link `l1`: is not below base link `l2`"),
        (robot(&[], ""), Options { tip: Some("l2".into()), max_joints: Some(1), ..Options::default() }, "arm.urdf: chain: 2 moving joints (j1, j2) are more than this build supports (1)"),
        (robot(&[], ""), Options { tip: Some("l2".into()), locked: vec![("j9".into(), 0.0)], ..Options::default() }, "arm.urdf: locked joint `j9`: is not a joint of this robot"),
        (robot(&[(r#"effort="10" velocity="2" lower="-1""#, r#"effort="0" velocity="2" lower="-1""#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): limit effort = 0: must be > 0"),
        (robot(&[(r#"lower="-1" upper="1""#, r#"lower="1" upper="-1""#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): limit lower = 1 > upper = -1"),
        (robot(&[(r#"<limit effort="10" velocity="2" lower="-1" upper="1"/>"#, "")], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): a revolute joint needs <limit>"),
        (robot(&[(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): axis must not be zero"),
        (robot(&[(r#"<origin xyz="0 0 0.3"/>"#, r#"<origin xyz="0 0.3"/>"#)], ""), tip("l2"), "arm.urdf: <origin> (line 9): `xyz` = \"0 0.3\": must be 3 numbers"),
        (robot(&[(r#"<child link="l1"/>"#, r#"<child link="l9"/>"#)], ""), tip("l2"), "arm.urdf: joint `j1` (line 3): names link `l9`, which is not defined"),
        (robot(&[], r#"<joint name="j1" type="fixed"><parent link="l2"/><child link="x"/></joint><link name="x"/>"#), tip("l2"), "arm.urdf: joint `j1` (line 24): is defined twice"),
        ("<robot name=\"r\"><link name=\"a\"></robot>".into(), Options::default(), "arm.urdf: not well-formed XML: expected 'link' tag, not 'robot' at 1:32"),
        ("<model/>".into(), Options::default(), "arm.urdf: <model> (line 1): the root element must be <robot>"),
    ];
    let wrong: Vec<String> = cases
        .iter()
        .filter_map(|(xml, options, want)| {
            let got = error(xml, options);
            (got != *want).then(|| format!("got  {got}\nwant {want}"))
        })
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_cycle_is_not_a_tree() {
    let xml = robot(
        &[],
        r#"<link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
    );
    assert_eq!(error(&xml, &tip("l2")), "arm.urdf: link `a`: is on a cycle of joints: not a tree");
}

#[test]
fn a_missing_file_is_named() {
    let e = tlsmc_urdf::load("/nonexistent/arm.urdf", &Options::default())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/arm.urdf: cannot read:"), "{e}");
}

#[test]
fn arm_errors_name_the_joint() {
    let spec = parse_str(&robot(&[], ""), "arm.urdf", &tip("l2")).unwrap();
    let e = tlsmc_urdf::arm::<3>(&spec, "arm.urdf", tlsmc_core::ArmOptions::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "arm.urdf: chain: has 2 moving joints (j1, j2); this arm is built for 3");
    let mut bad = spec.clone();
    bad.joints[1].damping = -1.0;
    let e = tlsmc_urdf::arm::<2>(&bad, "arm.urdf", tlsmc_core::ArmOptions::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "arm.urdf: joint `j2`: `damping` = -1: must be finite and ≥ 0");
}
