//! Every bad input of issue 15 is refused up front: the binary exits with status 1 and writes exactly one line
//! to stderr, `error: …`, that names the argument (or the file, line and key) and the value; no output
//! directory and no partial directory is left behind. Sizes that would exhaust memory or disk are among them:
//! each is refused before any allocation or write, from the run's computed needs.
//!
//! And the other half of the promise: inputs that are valid but unusual are served (a seed of 2⁶⁴ − 1), and a
//! run's `config.toml`, copied with its directory anywhere, repeats the run byte for byte.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// A valid simulate config (paper-hold) with `extra` replacing or adding keys.
fn sim_config(dt: f64, duration: &str) -> String {
    format!(
        "arm = \"paper\"\ndt = {dt:e}\nduration = {duration}\ninverse = \"dyn\"\n\n[initial]\nq_free = [2.2, -1.2]\n\
         branch = \"minus\"\n\n[trajectory]\nkind = \"hold\"\npoint = [0.0, 2.2]\n\n[[forces]]\nat = \"2:1.0\"\n\
         force = [50.0, -86.6]\non = 0.2\n"
    )
}

/// A study file whose force table is `force` (magnitude and direction fixed) plus `top` keys.
fn study(top: &str, force: &str) -> String {
    format!("rollouts = 8\n{top}\n[force]\nmagnitude = 10\ndirection = 0\n{force}\n")
}

struct Case {
    name: &'static str,
    args: Vec<String>,
    /// (file name, text) written into the case's directory first.
    files: Vec<(&'static str, String)>,
    /// Texts the one line must contain: the argument or key, and its value.
    says: Vec<&'static str>,
}

fn case(name: &'static str, args: &str, says: &[&'static str]) -> Case {
    Case {
        name,
        args: args.split_whitespace().map(String::from).collect(),
        files: Vec::new(),
        says: says.to_vec(),
    }
}

fn with_file(mut c: Case, name: &'static str, text: String) -> Case {
    c.files.push((name, text));
    c
}

fn cases() -> Vec<Case> {
    let sweep = "sweep --cpu --target 0,2.2 --at 2:1.0";
    let mut v = vec![
        // sizes: memory, disk, links, steps
        case(
            "paper body points",
            "paper --cpu --grid 8 --body 100000000 --body-grid 2 --out OUT",
            &["--body 100000000", "in memory", "available"],
        ),
        case(
            "sweep grid",
            &format!("{sweep} --grid 1000000000 --out OUT"),
            &["--grid 1000000000", "would write", "free there"],
        ),
        case(
            "sweep body",
            "sweep --cpu --target 0,2.2 --body 1000000000 --out OUT",
            &["--body 1000000000", "in memory"],
        ),
        case(
            "sweep body 10⁷",
            "sweep --cpu --target 0,2.2 --body 10000000 --out OUT",
            &["--body 10000000", "in memory"],
        ),
        case(
            "eval links",
            "eval --arm paper:1000000000 --q 1 --at 1:0.5",
            &["--arm paper:1000000000", "1024 links"],
        ),
        case(
            "montecarlo rollouts",
            "montecarlo --cpu --rollouts 1000000000000 --out OUT",
            &["--rollouts 1000000000000", "in memory"],
        ),
        case(
            "validate cells",
            "validate --cells 100000000000",
            &["--cells 100000000000", "in memory"],
        ),
        case(
            "validate spatial configs",
            "validate --spatial-configs 100000000",
            &["--spatial-configs 100000000", "at most"],
        ),
        case(
            "bench spatial cpu configs",
            "bench sweep --arm panda --cpu-configs 10000000",
            &["--cpu-configs 10000000", "524288 configurations"],
        ),
        case(
            "bench rollouts",
            "bench rollouts --rollouts 1000000000000",
            &["--rollouts 1000000000000", "in memory"],
        ),
        case(
            "bench rollouts of a URDF arm",
            "bench rollouts --arm panda --rollouts 1000000000000",
            &["--rollouts 1000000000000", "in memory"],
        ),
        case(
            "validate spatial rollouts",
            "validate --spatial-rollouts 1000000000000",
            &["--spatial-rollouts 1000000000000", "in memory"],
        ),
        case(
            "montecarlo of a URDF arm",
            "montecarlo --arm panda --rollouts 1000000000000 --out OUT",
            &["--rollouts 1000000000000", "in memory"],
        ),
        case("bench repeat", "bench sweep --repeat 0", &["--repeat 0"]),
        case(
            "bench target",
            "bench sweep --target nan,2",
            &["--target nan,2", "finite"],
        ),
        case(
            "paper grid",
            "paper --cpu --grid 1000000000 --out OUT",
            &["--grid 1000000000", "would write"],
        ),
        case(
            "sweep grid on this disk",
            &format!("{sweep} --at 3:1.0 --at 4:1.0 --at 1:1.0 --grid 100000 --out OUT"),
            &["--grid 100000", "would write", "free there"],
        ),
        with_file(
            case(
                "simulate duration",
                "simulate --config DIR/long.toml --out OUT",
                &["duration = 1e12", "steps"],
            ),
            "long.toml",
            sim_config(1e-3, "1e12"),
        ),
        with_file(
            case(
                "simulate dt",
                "simulate --config DIR/fine.toml --out OUT",
                &["dt = 1e-300", "steps"],
            ),
            "fine.toml",
            sim_config(1e-300, "5.0"),
        ),
        with_file(
            case(
                "study duration",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["dt = 1e-300", "steps"],
            ),
            "s.toml",
            study("dt = 1e-300", "position = 0.5\nonset = 0.2"),
        ),
        // validations that compare nothing
        case(
            "validate nothing",
            "validate --arms 0 --rollouts 0 --spatial-configs 0 --spatial-rollouts 0",
            &["--arms 0", "nothing would be compared"],
        ),
        case(
            "validate no cells",
            "validate --cells 0",
            &["--cells 0", "nothing would be compared"],
        ),
        // inputs once accepted silently
        with_file(
            case(
                "position off the link",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["force.position", "[0.05, 2]"],
            ),
            "s.toml",
            study("", "position = {uniform = [0.05, 2.0]}\nonset = 0.2"),
        ),
        with_file(
            case(
                "negative onset",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["force.onset", "-0.1"],
            ),
            "s.toml",
            study("", "position = 0.5\nonset = -0.1"),
        ),
        with_file(
            case(
                "onset after the end",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["force.onset", "5"],
            ),
            "s.toml",
            study("", "position = 0.5\nonset = 5"),
        ),
        with_file(
            case(
                "negative force duration",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["force.duration", "-1"],
            ),
            "s.toml",
            study("", "position = 0.5\nonset = 0.2\nduration = -1"),
        ),
        with_file(
            case(
                "two distributions",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["s.toml: line 6, force.position", "uniform and normal"],
            ),
            "s.toml",
            study(
                "",
                "position = {uniform = [0.05, 1.0], normal = [0.5, 0.1]}\nonset = 0.2",
            ),
        ),
        with_file(
            case(
                "unsaved trajectory",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["save_trajectories", "99999"],
            ),
            "s.toml",
            study("save_trajectories = [99999]", "position = 0.5\nonset = 0.2"),
        ),
        with_file(
            case(
                "repeated inverse",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["inverses", "\"dyn\" is given twice"],
            ),
            "s.toml",
            study(
                "inverses = [\"dyn\", \"dyn\"]",
                "position = 0.5\nonset = 0.2",
            ),
        ),
        case(
            "every 0",
            "simulate --scenario paper-hold --every 0 --out OUT",
            &["--every 0"],
        ),
        case(
            "adapter matching nothing",
            "info --adapter nosuchadapter",
            &["--adapter nosuchadapter", "no adapter matches"],
        ),
        case(
            "overflowing force",
            "eval --q 2.2,-1.2,1.77,-2.58 --at 2:1.0 --force 1e308,1e308 --json",
            &["--force 1e308,1e308", "overflows"],
        ),
        case(
            "overflowing weights",
            "eval --q 2.2,-1.2,1.77,-2.58 --at 2:1.0 --weights 1,1e308,1e-308,1 --json",
            &["--weights 1,1e308,1e-308,1", "not a finite number"],
        ),
        case(
            "target out of reach",
            "sweep --cpu --target 0,5 --at 2:1.0 --grid 8 --out OUT",
            &["--target 0,5", "𝒜 is empty"],
        ),
        case(
            "range wider than f64",
            "sweep --cpu --target 0,2.2 --at 2:1.0 --grid 8 --range=-1e308,1e308 --out OUT",
            &["--range -1e308,1e308", "overflows"],
        ),
        case(
            "empty redundant space",
            "sweep --cpu --target 0,2.2 --at 2:1.0 --grid 2 --range=3,3.1 --out OUT",
            &[
                "--target 0,2.2",
                "no cell of the grid lies in the redundant space",
            ],
        ),
        // spatial sweeps (URDF arms over the self-motion manifold)
        case(
            "urdf target of two numbers",
            "sweep --cpu --arm panda --at panda_link4:0,0,0 --target 0.4,0.1 --out OUT",
            &["--target 0.4,0.1", "expected 3 values"],
        ),
        case(
            "urdf target missing",
            "sweep --cpu --arm panda --at panda_link4:0,0,0 --out OUT",
            &["--target", "required"],
        ),
        case(
            "urdf target and pose",
            "sweep --cpu --arm panda --at panda_link4:0,0,0 --target 0.4,0.1,0.5 --target-pose 0.4,0.1,0.5,0,0,0,1 --out OUT",
            &["--target-pose 0.4,0.1,0.5,0,0,0,1", "not both"],
        ),
        case(
            "urdf zero quaternion",
            "sweep --cpu --arm panda --at panda_link4:0,0,0 --target-pose 0.4,0.1,0.5,0,0,0,0 --out OUT",
            &["--target-pose 0.4,0.1,0.5,0,0,0,0", "non-zero"],
        ),
        case(
            "urdf unknown link",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link99:0,0,0 --out OUT",
            &["--at panda_link99:0,0,0", "no link"],
        ),
        case(
            "urdf unknown free joint",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --free panda_joint9 --out OUT",
            &["--free panda_joint9", "no moving joint"],
        ),
        case(
            "urdf free joint twice",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --free panda_joint1,panda_joint1 --out OUT",
            &["--free panda_joint1,panda_joint1", "named twice"],
        ),
        case(
            "urdf too many free joints",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --free panda_joint1,panda_joint2,panda_joint3,panda_joint5,panda_joint6 --out OUT",
            &["--free panda_joint1,panda_joint2,panda_joint3,panda_joint5,panda_joint6", "at most n − m = 4"],
        ),
        case(
            "urdf grid counts",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --grid 4,4 --out OUT",
            &["--grid 4,4", "give one count or 4"],
        ),
        case(
            "urdf grid in memory",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --grid 1000 --out OUT",
            &["--grid 1000", "in memory", "available"],
        ),
        case(
            "urdf seeds on this disk",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --seeds 65536 --out OUT",
            &["--seeds 65536", "would write", "free there"],
        ),
        case(
            "urdf seeds 0",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --seeds 0 --out OUT",
            &["--seeds 0", "give 1 to"],
        ),
        case(
            "urdf limits",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --limits maybe --out OUT",
            &["--limits maybe", "urdf or none"],
        ),
        case(
            "urdf force direction",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --force-dir 0,0,0 --out OUT",
            &["--force-dir 0,0,0", "non-zero"],
        ),
        case(
            "urdf body 0",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --body 0 --out OUT",
            &["--body 0", "points per link"],
        ),
        case(
            "urdf range",
            "sweep --cpu --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --range 0,1 --out OUT",
            &["--range", "planar arms only"],
        ),
        case(
            "urdf target out of reach",
            "sweep --cpu --arm panda --target 5,5,5 --at panda_link4:0,0,0 --out OUT",
            &["--target 5,5,5", "𝒜 is empty"],
        ),
        with_file(
            case(
                "render of a spatial sweep",
                "render DIR --out OUT",
                &["a URDF arm's sweep over its self-motion manifold", "sweep --png"],
            ),
            "summary.json",
            "{\"kind\": \"manifold\"}".into(),
        ),
        case(
            "planar free joints",
            "sweep --cpu --target 0,2.2 --at 2:1.0 --free q1 --out OUT",
            &["--free", "only for URDF arms"],
        ),
        // messages and conventions
        case(
            "negative link read as a value",
            "eval --q 2.2,-1.2,1.77,-2.58 --at -1:0.5",
            &["--at -1:0.5"],
        ),
        case(
            "paper grid 1",
            "paper --cpu --grid 1 --out OUT",
            &["--grid 1", "at least 4 cells"],
        ),
        with_file(
            case(
                "simulate config error",
                "simulate --config DIR/c.toml --out OUT",
                &["c.toml: line 2, dt:"],
            ),
            "c.toml",
            sim_config(1e-3, "5.0").replace("dt = 1e-3", "dt = \"fast\""),
        ),
        with_file(
            case(
                "study config error",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["s.toml: line 2, bogus:", "unknown field"],
            ),
            "s.toml",
            study("bogus = 1", "position = 0.5\nonset = 0.2"),
        ),
        with_file(
            case(
                "seed past TOML integers",
                "montecarlo --cpu --config DIR/s.toml --out OUT",
                &["s.toml: line 2, seed:", "write a larger seed as text"],
            ),
            "s.toml",
            study("seed = 18446744073709551615", "position = 0.5\nonset = 0.2"),
        ),
    ];
    let cap = "capability --cpu --at panda_link4:0,0,0 --samples 1000 --out OUT";
    v.extend([
        case(
            "capability voxel zero",
            &format!("{cap} --voxel 0"),
            &["--voxel 0", "finite number > 0"],
        ),
        case(
            "capability voxels past 2^32",
            &format!("{cap} --voxel 1e-4"),
            &["--voxel 0.0001", "more than 2³² − 1 voxels"],
        ),
        case(
            "capability voxels past memory",
            &format!("{cap} --voxel 0.002"),
            &["--voxel 0.002", "in memory", "available"],
        ),
        case(
            "capability samples past 2^32",
            "capability --cpu --at panda_link4:0,0,0 --samples 5e9 --out OUT",
            &["--samples 5e9", "2³² − 1"],
        ),
        case(
            "capability samples not whole",
            "capability --cpu --at panda_link4:0,0,0 --samples 1.5 --out OUT",
            &["--samples 1.5", "whole number"],
        ),
        case(
            "capability samples zero",
            "capability --cpu --at panda_link4:0,0,0 --samples 0 --out OUT",
            &["--samples 0", "from 1"],
        ),
        case(
            "capability without a force point",
            "capability --cpu --samples 10 --out OUT",
            &["--at", "LINK:X,Y,Z"],
        ),
        case(
            "capability unknown link",
            "capability --cpu --at nolink:0,0,0 --samples 10 --out OUT",
            &["--at nolink:0,0,0", "no link"],
        ),
        case(
            "capability force on the base",
            "capability --cpu --at panda_link0:0,0,0 --samples 10 --out OUT",
            &["--at panda_link0:0,0,0", "fixed to the world"],
        ),
        case(
            "capability planar arm",
            "capability --cpu --arm paper --at 2:1.0 --samples 10 --out OUT",
            &["--arm paper", "spatial arms"],
        ),
        case(
            "capability slice axis",
            &format!("{cap} --slice w=1"),
            &["--slice w=1", "x, y or z"],
        ),
        case(
            "capability slice outside",
            &format!("{cap} --slice z=5"),
            &["--slice z=5", "outside the voxel box"],
        ),
        with_file(
            case(
                "capability config key",
                "capability --cpu --config DIR/c.toml --out OUT",
                &["c.toml: line 1, bogus:", "unknown field"],
            ),
            "c.toml",
            "bogus = 1\n".to_string(),
        ),
    ]);
    v.extend(crafted_arm_cases());
    v.extend(far_point_cases());
    v.extend(out_of_range_value_cases());
    if common::gpu().is_some() {
        // on the GPU, the 16-link limit comes before any shader is compiled
        v.push(case(
            "GPU sweep with too many body points",
            "sweep --target 0,2.2 --at 2:1.0 --body 300000 --grid 8 --out OUT",
            &["(--at, --body)", "--cpu"],
        ));
        v.push(case(
            "GPU arm past 16 links",
            "sweep --target 0,2.2 --at 2:1.0 --grid 4 --arm paper:17 --out OUT",
            &["--arm paper:17", "at most 16 links"],
        ));
    } else {
        eprintln!("GPU PATH NOT RUN: the GPU link limit needs an adapter");
    }
    v
}

/// A URDF of `links` (`<link>` elements) and `joints` (`<joint>` elements), plus `extra` after them.
fn urdf(links: &[&str], joints: &[(&str, &str, &str, &str)], extra: &str) -> String {
    let mut s = String::from("<robot name=\"r\">\n");
    for l in links {
        s += &format!(
            "<link name=\"{l}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" \
             iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n"
        );
    }
    for (name, parent, child, inner) in joints {
        s += &format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
             <origin xyz=\"0 0 0.3\"/>{inner}</joint>\n"
        );
    }
    s + extra + "</robot>\n"
}

const AXIS_AND_LIMIT: &str =
    "<axis xyz=\"0 0 1\"/><limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"1\"/>";

/// Crafted and damaged arm files: each refused in one line before anything reads past what it must.
fn crafted_arm_cases() -> Vec<Case> {
    let two = |j2: &str| {
        urdf(
            &["base", "l1", "l2"],
            &[("j1", "base", "l1", AXIS_AND_LIMIT), ("j2", "l1", "l2", j2)],
            "",
        )
    };
    let deep = urdf(
        &["base"],
        &[],
        &("<x>".repeat(20000) + &"</x>".repeat(20000)),
    );
    let long = urdf(
        &["base"],
        &[],
        &format!("<!-- {} -->", " ".repeat(17 << 20)),
    );
    let many: Vec<String> = (0..1100).map(|k| format!("l{k}")).collect();
    let many_refs: Vec<&str> = many.iter().map(String::as_str).collect();
    let many = urdf(&many_refs, &[], "");
    let file = |name: &'static str, says: &[&'static str], fname: &'static str, text: String| {
        with_file(
            case(name, &format!("info --arm {fname}"), says),
            fname,
            text,
        )
    };
    vec![
        file("urdf nested 20000 deep", &["--arm deep.urdf", "nest more than 256 deep"], "deep.urdf", deep),
        file("urdf of 17 MiB", &["--arm long.urdf", "longer than the 16 MiB"], "long.urdf", long),
        file("urdf of 1100 links", &["--arm many.urdf", "1100 links exceed the 1024"], "many.urdf", many),
        file(
            "urdf link named twice",
            &["--arm twice.urdf", "two links are named \"l1\""],
            "twice.urdf",
            urdf(&["base", "l1", "l1"], &[("j1", "base", "l1", AXIS_AND_LIMIT)], ""),
        ),
        file(
            "urdf joint named twice",
            &["--arm jtwice.urdf", "two joints are named \"j1\""],
            "jtwice.urdf",
            urdf(
                &["base", "l1", "l2"],
                &[("j1", "base", "l1", AXIS_AND_LIMIT), ("j1", "l1", "l2", AXIS_AND_LIMIT)],
                "",
            ),
        ),
        file(
            "urdf loop beside the chain",
            &["--arm loop.urdf", "on a loop of joints"],
            "loop.urdf",
            urdf(
                &["base", "l1", "a", "b"],
                &[
                    ("j1", "base", "l1", AXIS_AND_LIMIT),
                    ("ja", "a", "b", AXIS_AND_LIMIT),
                    ("jb", "b", "a", AXIS_AND_LIMIT),
                ],
                "",
            ),
        ),
        file(
            "urdf revolute joint without limit",
            &["--arm nolimit.urdf", "joint j2", "without a range"],
            "nolimit.urdf",
            two("<axis xyz=\"0 0 1\"/>"),
        ),
        file(
            "urdf axis too short to normalise",
            &["--arm tiny.urdf", "joint j2", "<axis xyz=\"1e-320 0.0 0.0\">"],
            "tiny.urdf",
            two("<axis xyz=\"1e-320 0 0\"/><limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"1\"/>"),
        ),
        file(
            "urdf unexpanded xacro",
            &["--arm x.urdf", "unexpanded xacro"],
            "x.urdf",
            "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:include filename=\"a.xacro\"/>\
             <link name=\"base\"/></robot>"
                .into(),
        ),
        file(
            "urdf not well-formed",
            &["--arm bad.urdf", "not a readable URDF file"],
            "bad.urdf",
            "<robot name=\"r\"><link name=\"base\"></robot>".into(),
        ),
    ]
}

/// Force points so far from their link that J_F and s overflow: refused by every command that takes one, on
/// either path (before this was checked, eval and the --cpu paths looped on infinities and the GPU paths wrote
/// empty results).
fn far_point_cases() -> Vec<Case> {
    let q = "--q 0,-0.785398,0,-2.356194,0,1.570796,0.785398";
    let far = "panda_link4:1e308,0,0";
    let says: &[&'static str] = &["--at panda_link4:1e308,0,0", "within 1000 m"];
    vec![
        case(
            "eval far point",
            &format!("eval --arm panda {q} --at {far}"),
            says,
        ),
        case(
            "sweep far point",
            &format!("sweep --cpu --arm panda --target 0.4,0.1,0.5 --at {far} --out OUT"),
            says,
        ),
        case(
            "sweep far point on the GPU",
            &format!("sweep --arm panda --target 0.4,0.1,0.5 --at {far} --out OUT"),
            says,
        ),
        case(
            "capability far point",
            &format!(
                "capability --cpu --arm panda --at {far} --voxel 0.2 --samples 1000 --out OUT"
            ),
            says,
        ),
        case(
            "capability far point on the GPU",
            &format!("capability --arm panda --at {far} --voxel 0.2 --samples 1000 --out OUT"),
            says,
        ),
    ]
}

/// Values that used to be accepted silently (issue 33): a negative or giganewton-plus force (1e30 N: every
/// rollout diverged and the medians were NaN, exit 0), a radius beyond the force-point bound, a joint value of 1e308, a
/// voxel wider than the arm's reach.
fn out_of_range_value_cases() -> Vec<Case> {
    let panda = |force: &str| {
        format!("arm = \"panda\"\nrollouts = 4\nduration = 0.1\n[force]\n{force}\nposition = 0.5\nonset = 0.0\n")
    };
    let file = |name: &'static str, says: &[&'static str], text: String| {
        with_file(
            case(name, "montecarlo --cpu --config DIR/s.toml --out OUT", says),
            "s.toml",
            text,
        )
    };
    vec![
        file(
            "study negative magnitude",
            &["force.magnitude = -30", "fall outside [0, 1000000000]"],
            panda("magnitude = -30.0\nradius = 0.06"),
        ),
        file(
            "study magnitude of 1e30 N",
            &["force.magnitude = 1e30", "fall outside [0, 1000000000]"],
            panda("magnitude = 1e30\nradius = 0.06"),
        ),
        file(
            "study radius of 1e300 m",
            &["force.radius = 1e300", "fall outside [0, 1000]"],
            panda("magnitude = 30.0\nradius = 1e300"),
        ),
        file(
            "planar study negative magnitude",
            &["force.magnitude = -10", "fall outside [0, 1000000000]"],
            study("", "position = 0.5\nonset = 0.1").replace("magnitude = 10", "magnitude = -10"),
        ),
        case(
            "urdf joint value 1e308",
            "eval --arm panda --q 1e308,0,0,-1.5,0,1.5,0 --at panda_link4:0,0,0",
            &["--q 1e308,0,0,-1.5,0,1.5,0", "joint 1 is 1e308", "±10000"],
        ),
        case(
            "planar joint value 1e308",
            "eval --arm paper --q 1e308,0,0,0 --at 2:1.0",
            &["--q 1e308,0,0,0", "joint 1 is 1e308"],
        ),
        with_file(
            case(
                "merge of an unsplit sweep",
                "merge DIR/un DIR/un --out OUT",
                &["un: not a shard", "sweep --shard I/N"],
            ),
            "un/config.toml",
            "arm = \"paper\"\ntarget = [0.0, 2.2]\nat = [\"2:1.0\"]\n".into(),
        ),
        case(
            "voxel wider than the reach",
            "capability --cpu --arm panda --at panda_link4:0,0,0 --voxel 1e300 --samples 1000 --out OUT",
            &["--voxel 1e300", "wider than the arm's reach"],
        ),
    ]
}

/// Runs the binary in `dir` with `args` (`DIR` and `OUT` replaced by the case's directory and output).
fn run_in(dir: &Path, args: &[String]) -> (i32, String) {
    let out = dir.join("out");
    let args: Vec<String> = args
        .iter()
        .map(|a| {
            a.replace("OUT", out.to_str().unwrap())
                .replace("DIR", dir.to_str().unwrap())
        })
        .collect();
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(&args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", &runtime)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs the binary");
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut text).ok();
        text
    });
    // a refusal takes well under a second; a command still running after this long has hung (a case that loops
    // on an infinity is a failure, not a test that never ends)
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code().unwrap_or(-1);
        }
        if std::time::Instant::now() > deadline {
            child.kill().ok();
            child.wait().ok();
            break -2;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    (code, reader.join().unwrap())
}

fn every_bad_input_is_refused_in_one_line_leaving_nothing() {
    let mut failures = Vec::new();
    for c in cases() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        for (name, text) in &c.files {
            std::fs::create_dir_all(dir.join(name).parent().unwrap()).unwrap();
            std::fs::write(dir.join(name), text).unwrap();
        }
        let (code, stderr) = run_in(dir, &c.args);
        // Mesa's software drivers may complain about the runtime directory on their own; not ours
        let lines: Vec<&str> = stderr
            .lines()
            .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
            .collect();
        let mut why = Vec::new();
        if code != 1 {
            why.push(format!("exit status {code}, not 1"));
        }
        if lines.len() != 1 || !lines[0].starts_with("error: ") {
            why.push(format!("stderr is not one `error:` line: {lines:?}"));
        }
        for s in &c.says {
            if !stderr.contains(s) {
                why.push(format!("the message does not say {s:?}"));
            }
        }
        // nothing left: no output, no partial directory, only the probe files (and the runtime directory)
        let mut left: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| {
                n != "xdg"
                    && !c
                        .files
                        .iter()
                        .any(|(f, _)| f == n || f.starts_with(&format!("{n}/")))
            })
            .collect();
        left.sort();
        if !left.is_empty() {
            why.push(format!("left behind: {left:?}"));
        }
        if !why.is_empty() {
            failures.push(format!(
                "{} ({}): {}\n  stderr: {stderr}",
                c.name,
                c.args.join(" "),
                why.join("; ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Two identical runs of `simulate` (a pair, with its figures) and of `paper` write the same bytes everywhere but
/// in `run.json`, where the command line, the date and the timings are (issue 33: they were in `summary.json` and
/// `index.html` too).
fn two_identical_runs_differ_only_in_run_json() {
    let tmp = tempfile::tempdir().unwrap();
    for args in [
        &["simulate", "--scenario", "paper-line", "--cpu"][..],
        &[
            "paper",
            "--cpu",
            "--grid",
            "12",
            "--body",
            "2",
            "--body-grid",
            "6",
        ][..],
    ] {
        let outs: Vec<PathBuf> = ["a", "b"]
            .iter()
            .map(|k| tmp.path().join(format!("{}-{k}", args[0])))
            .collect();
        for out in &outs {
            let mut a = args.to_vec();
            a.extend(["--out", out.to_str().unwrap()]);
            cli_ok(tmp.path(), &a);
        }
        let (ta, tb) = (common::tree(&outs[0]), common::tree(&outs[1]));
        assert_eq!(ta, tb, "{}: the same files", args[0]);
        assert!(ta.iter().any(|p| p.ends_with("summary.json")));
        let mut differ = Vec::new();
        for p in &ta {
            if std::fs::read(outs[0].join(p)).unwrap() != std::fs::read(outs[1].join(p)).unwrap() {
                differ.push(p.display().to_string());
            }
        }
        differ.retain(|p| !p.ends_with("run.json"));
        assert!(
            differ.is_empty(),
            "{}: {differ:?} differ between two identical runs",
            args[0]
        );
    }
}

/// The memory check takes the process's own limits (issue 33): under `ulimit -v` a sweep whose buffers would
/// not fit in the address space left is refused up front in one line that names the flag and the bound, where it
/// used to pass the check (against MemAvailable alone) and abort with a backtrace.
fn a_process_memory_limit_bounds_the_memory_check() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 600000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_forcesweep"))
        .args([
            "sweep", "--target", "0,2.2", "--at", "2:1.0", "--body", "100000", "--grid", "8",
            "--cpu", "--out",
        ])
        .arg(&out)
        .env("XDG_RUNTIME_DIR", tmp.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .collect();
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("--body 100000") && lines[0].contains("ulimit -v"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// A sweep with no cell in 𝒜 cannot be made by `sweep` (it refuses), but a merge of shards that hold none can:
/// `render` then says that there is nothing to draw, not that the fields were left out, and draws nothing.
fn render_of_a_sweep_without_cells_in_the_redundant_space_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let sweep =
        "sweep --cpu --target 0,2.2 --at 2:1.0 --grid 2 --range=3,3.1 --shard 0/1 --out shard";
    cli_ok(d, &sweep.split_whitespace().collect::<Vec<_>>());
    cli_ok(d, &["merge", "shard", "--out", "empty"]);
    let (code, stderr) = run_in(
        d,
        &[
            "render".into(),
            "empty".into(),
            "--out".into(),
            "pngs".into(),
        ],
    );
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .collect();
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("empty: no cell of the sweep lies in the redundant space"),
        "{stderr}"
    );
    assert!(!lines[0].contains("--fields none"), "{stderr}");
    assert!(!d.join("pngs").exists(), "render left its output directory");
}

fn cli_ok(dir: &Path, args: &[&str]) {
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let (code, stderr) = run_in(dir, &args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
}

fn the_largest_seed_is_a_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let max = "18446744073709551615";
    cli_ok(
        d,
        &[
            "montecarlo",
            "--cpu",
            "--rollouts",
            "2",
            "--seed",
            max,
            "--out",
            "a",
        ],
    );
    let cfg = std::fs::read_to_string(d.join("a/config.toml")).unwrap();
    assert!(cfg.contains(&format!("seed = \"{max}\"")), "{cfg}");
    // read back from the config it wrote: the same rollouts
    cli_ok(
        d,
        &[
            "montecarlo",
            "--cpu",
            "--config",
            "a/config.toml",
            "--out",
            "b",
        ],
    );
    assert_eq!(
        std::fs::read(d.join("a/rollouts.csv")).unwrap(),
        std::fs::read(d.join("b/rollouts.csv")).unwrap()
    );
    // and another seed gives other draws: the seed was used, not dropped
    cli_ok(
        d,
        &[
            "montecarlo",
            "--cpu",
            "--rollouts",
            "2",
            "--seed",
            "7",
            "--out",
            "c",
        ],
    );
    assert_ne!(
        std::fs::read(d.join("a/rollouts.csv")).unwrap(),
        std::fs::read(d.join("c/rollouts.csv")).unwrap()
    );
}

/// A three-link arm file, not a preset.
const ARM: &str = "[[links]]\nlength = 1.0\nmass = 1.0\ncom = 0.5\ninertia = 0.08\nfriction = 5.0\n\
                   [[links]]\nlength = 0.8\nmass = 0.7\ncom = 0.4\ninertia = 0.05\nfriction = 4.0\n\
                   [[links]]\nlength = 0.6\nmass = 0.5\ncom = 0.3\ninertia = 0.02\nfriction = 3.0\n";

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

/// Every file of `a` but those named in `skip` has the same bytes in `b`.
fn same_files(a: &Path, b: &Path, skip: &[&str]) {
    let fa = files(a);
    assert!(!fa.is_empty());
    for p in fa {
        let name = p.file_name().unwrap().to_str().unwrap();
        if skip.contains(&name) {
            continue;
        }
        assert_eq!(
            std::fs::read(&p).unwrap(),
            std::fs::read(b.join(name)).unwrap_or_default(),
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn a_config_copied_elsewhere_repeats_its_run_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("work");
    let away = tmp.path().join("far/away");
    std::fs::create_dir_all(work.join("arms")).unwrap();
    std::fs::create_dir_all(&away).unwrap();
    std::fs::write(work.join("arms/three.toml"), ARM).unwrap();
    let sim = sim_config(1e-3, "0.5")
        .replace("arm = \"paper\"", "arm = \"three.toml\"")
        .replace("q_free = [2.2, -1.2]", "q_free = [0.3]")
        .replace("point = [0.0, 2.2]", "point = [1.2, 1.0]")
        .replace("at = \"2:1.0\"", "at = \"2:0.4\"");
    std::fs::write(work.join("arms/sim.toml"), sim).unwrap();
    // the configs name the arm relative to their own directory, and run from another one
    cli_ok(
        &work,
        &[
            "sweep",
            "--cpu",
            "--arm",
            "arms/three.toml",
            "--target",
            "1.2,1.0",
            "--at",
            "2:0.4",
            "--grid",
            "24",
            "--out",
            "sweep",
        ],
    );
    cli_ok(
        &work,
        &[
            "simulate",
            "--config",
            "arms/sim.toml",
            "--no-png",
            "--out",
            "sim",
        ],
    );
    std::fs::write(
        work.join("arms/study.toml"),
        "arm = \"three.toml\"\nrollouts = 4\nduration = 0.5\noptimise = [\"2:0.4\"]\n[trajectory]\nkind = \"hold\"\npoint = [1.2, 1.0]\n[initial]\nq_free = [0.3]\nbranch = \"minus\"\n",
    )
    .unwrap();
    cli_ok(
        &work,
        &[
            "montecarlo",
            "--cpu",
            "--config",
            "arms/study.toml",
            "--out",
            "mc",
        ],
    );
    for (run, skip) in [
        ("sweep", &["run.json"][..]),
        // the command line and the timing are in run.json alone
        ("sim", &["run.json"][..]),
        ("mc", &["run.json"][..]),
    ] {
        let cfg = std::fs::read_to_string(work.join(run).join("config.toml")).unwrap();
        assert!(cfg.contains("arm = \"arm.toml\""), "{run}: {cfg}");
        assert!(
            work.join(run).join("arm.toml").is_file(),
            "{run}: arm.toml beside config.toml"
        );
        // copy the directory far away and repeat from there, in yet another working directory
        let copy = away.join(run);
        std::fs::create_dir_all(&copy).unwrap();
        for p in files(&work.join(run)) {
            std::fs::copy(&p, copy.join(p.file_name().unwrap())).unwrap();
        }
        let sub = match run {
            "sweep" => "sweep",
            "sim" => "simulate",
            _ => "montecarlo",
        };
        let cfg_path = copy.join("config.toml");
        let again = tmp.path().join(format!("{run}-again"));
        let mut args = vec![
            sub,
            "--config",
            cfg_path.to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
        ];
        args.push(if run == "sim" { "--no-png" } else { "--cpu" });
        cli_ok(tmp.path(), &args);
        same_files(&work.join(run), &again, skip);
    }
}

crate::common::tests!(
    cpu: [
        every_bad_input_is_refused_in_one_line_leaving_nothing,
        render_of_a_sweep_without_cells_in_the_redundant_space_says_so,
        the_largest_seed_is_a_seed,
        a_config_copied_elsewhere_repeats_its_run_byte_for_byte,
        a_process_memory_limit_bounds_the_memory_check,
        two_identical_runs_differ_only_in_run_json,
    ],
    gpu: [
    ],
);
