//! Hostile files: every input is bounded (size, element counts), refused early, without blocking,
//! and read by iterative, linear passes; implausible bodies are refused when the file is read.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use tlsmc_urdf::{load, parse_str, Options, MAX_BYTES, MAX_ELEMENTS};

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

/// `n` joints of `kind` in a row from link `l0`, each child carrying 1 kg; with `head`, a
/// revolute joint from a massless base to `l0` (1 kg) comes first.
fn chain(n: usize, kind: &str, head: bool) -> String {
    let mut s = String::from(r#"<robot name="r">"#);
    if head {
        let _ = write!(
            s,
            r#"<link name="base"/><joint name="j" type="revolute"><parent link="base"/><child link="l0"/><axis xyz="0 0 1"/><limit effort="10" velocity="2" lower="-1" upper="1"/></joint><link name="l0">{INERTIAL}</link>"#
        );
    } else {
        s.push_str(r#"<link name="l0"/>"#);
    }
    let extra = if kind == "fixed" {
        r#"<origin xyz="0 0 0.001"/>"#
    } else {
        r#"<axis xyz="0 0 1"/><limit effort="10" velocity="2"/>"#
    };
    for i in 0..n {
        let _ = write!(
            s,
            "\n<joint name=\"f{i}\" type=\"{kind}\"><parent link=\"l{i}\"/><child link=\"l{}\"/>{extra}</joint><link name=\"l{}\">{INERTIAL}</link>",
            i + 1,
            i + 1
        );
    }
    s.push_str("</robot>");
    s
}

/// A base, one revolute joint, then `fixed` fixed joints in a row, each carrying 1 kg.
fn long_fixed_tail(fixed: usize) -> String {
    chain(fixed, "fixed", true)
}

/// A chain of `n` revolute joints.
fn revolute_chain(n: usize) -> String {
    chain(n, "revolute", false)
}

fn err(xml: &str) -> String {
    parse_str(xml, "arm.urdf", &Options::default()).unwrap_err().to_string()
}

/// Main recursed once per fixed joint when lumping (12 000 of them crashed the interpreter with
/// SIGSEGV). The longest tail allowed is lumped on a 64 KiB stack, with every kilogram kept.
#[test]
fn the_longest_fixed_tail_is_lumped_without_recursion() {
    // base, l0 and the tail's links: the most a file may have.
    let xml = long_fixed_tail(MAX_ELEMENTS - 2);
    let spec = std::thread::Builder::new()
        .stack_size(64 << 10)
        .spawn(move || parse_str(&xml, "tail.urdf", &Options::default()).unwrap())
        .unwrap()
        .join()
        .expect("lumping a long fixed tail must not overflow a small stack");
    assert_eq!(spec.len(), 1);
    assert!(
        (spec.joints[0].body.mass - (MAX_ELEMENTS - 1) as f64).abs() < 1e-6,
        "{}",
        spec.joints[0].body.mass
    );
}

/// Main took 11.5 s for 16 000 joints and ran past 30 s on a 100 000-joint chain before its
/// joint limit refused it: the element count is now refused as the elements are read.
#[test]
fn too_many_joints_are_refused_as_they_are_read() {
    for xml in [long_fixed_tail(12_000), revolute_chain(100_000)] {
        let t = Instant::now();
        let e = err(&xml);
        let took = t.elapsed();
        let rules = [
            format!("a URDF may have at most {MAX_ELEMENTS} "),
            format!("a URDF may have at most {MAX_BYTES}"),
        ];
        assert!(rules.iter().any(|r| e.contains(r.as_str())), "{e}");
        eprintln!("{} bytes refused in {took:?}: {e}", xml.len());
        // Debug build on a loaded machine: the XML parse of 2.9 MB alone takes 0.5 to 2.5 s.
        assert!(took < Duration::from_secs(10), "took {took:?}");
    }
}

/// Every pass is linear: a file of the most elements reads in about four times the time of one
/// of a quarter of them (main's line numbers and lookups made it sixteen times).
#[test]
fn reading_is_linear_in_the_file() {
    let (a, b) = (long_fixed_tail(MAX_ELEMENTS / 4), long_fixed_tail(MAX_ELEMENTS - 2));
    let once = |xml: &str| {
        let t = Instant::now();
        parse_str(xml, "tail.urdf", &Options::default()).unwrap();
        t.elapsed()
    };
    // Alternating rounds, best of each: the machine is shared and noisy.
    let (mut small, mut big) = (Duration::MAX, Duration::MAX);
    for _ in 0..5 {
        small = small.min(once(&a));
        big = big.min(once(&b));
    }
    let ratio = big.as_secs_f64() / small.as_secs_f64();
    eprintln!(
        "{} fixed joints: {small:?}; {}: {big:?}; ratio {ratio:.1}",
        MAX_ELEMENTS / 4,
        MAX_ELEMENTS - 2
    );
    assert!(ratio < 8.0, "4x the joints took {ratio:.1}x the time: not linear");
}

#[test]
fn text_past_the_size_limit_is_refused_before_parsing() {
    let xml = format!("<robot name=\"r\">{}</robot>", " ".repeat(MAX_BYTES));
    let t = Instant::now();
    let e = err(&xml);
    assert!(
        e.starts_with("arm.urdf: not well-formed XML: ") && e.contains("a URDF may have at most 8388608"),
        "{e}"
    );
    assert!(t.elapsed() < Duration::from_millis(100));
}

#[test]
fn a_flood_of_empty_elements_hits_the_node_limit() {
    let xml = format!("<robot name=\"r\">{}</robot>", "<a/>".repeat(MAX_BYTES / 4 - 8));
    assert!(err(&xml).contains("XML nodes: a URDF may have at most that many"), "{}", err(&xml));
}

#[cfg(unix)]
#[test]
fn non_regular_files_are_refused_without_blocking() {
    let dir = std::env::temp_dir().join(format!("tlsmc-urdf-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("arm.urdf");
    let _ = std::fs::remove_file(&fifo);
    let status = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(status.success());
    // On main this open blocked until a writer came (forever); run it in a thread to fail, not hang.
    let (tx, rx) = std::sync::mpsc::channel();
    for path in [fifo.clone(), "/dev/zero".into(), dir.clone()] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            let _ = tx.send((path.clone(), load(&path, &Options::default()).unwrap_err().to_string()));
        });
    }
    for _ in 0..3 {
        let (path, e) = rx.recv_timeout(Duration::from_secs(5)).expect("load must not block");
        eprintln!("{}: {e}", path.display());
        assert!(e.contains("a URDF must be a regular file"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_past_the_size_limit_is_refused_before_reading() {
    let path = std::env::temp_dir().join(format!("tlsmc-urdf-big-{}.urdf", std::process::id()));
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(MAX_BYTES as u64 + 1).unwrap();
    let e = load(&path, &Options::default()).unwrap_err().to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(
        e.ends_with(&format!("is {} bytes: a URDF may have at most {MAX_BYTES}", MAX_BYTES + 1)),
        "{e}"
    );
}

/// A link whose `<inertial>` is `mass` and the diagonal `ixx iyy izz`.
fn one_body(mass: &str, diag: [&str; 3], friction: &str) -> String {
    format!(
        r#"<robot name="r"><link name="base"/>
<joint name="j" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit effort="10" velocity="2"/><dynamics friction="{friction}"/></joint>
<link name="l1"><inertial><mass value="{mass}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link></robot>"#,
        diag[0], diag[1], diag[2]
    )
}

/// Main accepted these, and `Arm.step` returned NaN (mass 1e300) or states near 1e295
/// (friction 1e300); a body whose moments break the triangle inequality cannot exist.
#[test]
fn implausible_bodies_are_refused_naming_the_link() {
    let cases = [
        (
            one_body("1e300", ["0.1", "0.1", "0.1"], "0"),
            "link `l1` (line 3): mass = 1e300: must be at most 1e12 in magnitude",
        ),
        (
            one_body("1", ["1e300", "1e300", "1e300"], "0"),
            "link `l1` (line 3): inertia = 1e300: must be at most 1e12 in magnitude",
        ),
        (
            one_body("1", ["0.1", "0.1", "0.5"], "0"),
            "link `l1` (line 3): inertia = -0.3: principal moments must satisfy the triangle inequality",
        ),
        (
            one_body("1", ["0.1", "0.1", "0.1"], "1e300"),
            "joint `j` (line 2): dynamics friction = 1e300: must be at most 1e12",
        ),
    ];
    for (xml, want) in cases {
        let e = err(&xml);
        assert!(e.starts_with(&format!("arm.urdf: {want}")), "{e}\nwanted {want}");
    }
    // A thin rod (0, a, a) and a flat plate (a, b, a + b) are on the boundary and kept.
    for diag in [["0", "0.1", "0.1"], ["0.1", "0.2", "0.3"]] {
        parse_str(&one_body("1", diag, "0"), "arm.urdf", &Options::default()).unwrap();
    }
}

#[test]
fn errors_show_a_long_name_cut() {
    let name = "n".repeat(1 << 20);
    let xml = format!(r#"<robot name="r"><link name="base"/><joint name="{name}" type="bogus"/></robot>"#);
    let e = err(&xml);
    assert!(e.len() < 300, "{} bytes: {}", e.len(), &e[..200]);
    assert!(e.contains("… (1048576 bytes)"), "{e}");
}
