//! URDF arms against an independent rigid-body implementation: Pinocchio 4.1.0 (PyPI `pin`), run once in a
//! throwaway script whose numbers are the literals below. The script loaded each URDF with
//! `pinocchio.buildModelFromUrdf`, locked the joints off the chain at 0 with `buildReducedModel` (the Panda's two
//! finger joints; the mixed arm's `side_joint`), and at the configuration given computed, with the frame
//! Jacobians in `LOCAL_WORLD_ALIGNED`: the tip frame's position `x` and its 6×n Jacobian `J6` (linear rows first),
//! the force point's position and J_F = J_v − [R p]ₓ J_ω of the force link's frame for the point p in it,
//! H = `crba` (symmetrised), g = `computeGeneralizedGravity`, h = `rnea(q, q̇, 0)` − g, the forward dynamics
//! q̈ = `aba(q, q̇, τ − B q̇ + J_Fᵀ F₀)` with B = diag(`model.damping`), and in numpy s = σ_max(J H⁻¹ J_Fᵀ),
//! ψ = σ_max(J#ᵀ J_Fᵀ) for J⁺ and J̄ (J the 3 linear rows). Pinocchio's continuous joint takes (cos q, sin q).
//! Everything agrees to 1e-9.

use forcesweep::cpu::arm::{Arm, ChainForce, Task};
use forcesweep::cpu::inverse::{generalized, Inverse};
use forcesweep::cpu::measures::{psi, sensitivity};
use forcesweep::model::SpatialArm;
use glam::DVec3;
use nalgebra::{DMatrix, DVector};

/// The second URDF: a fixed world joint with a tilt, a revolute, a prismatic and a continuous joint, a fixed
/// bracket with mass between two moving joints, an unaligned revolute axis, a fixed tool, an off-chain revolute
/// link (held at 0, its mass counting in H), inertials with rpy origins and full tensors, a transmission and a
/// gazebo element (ignored).
const MIXED_URDF: &str = r#"<?xml version="1.0"?>
<robot name="mixed">
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.1 0.2 -0.3"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="2"/>
    <dynamics damping="0.7" friction="0.1"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.02 0.01 0.15" rpy="0.3 -0.2 0.5"/>
      <mass value="2.5"/>
      <inertia ixx="0.03" ixy="0.002" ixz="-0.001" iyy="0.025" iyz="0.003" izz="0.01"/>
    </inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0.05 0 0.3" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.4" effort="200" velocity="0.5"/>
    <dynamics damping="3.0"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0 0.02 0.1" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.018" iyz="-0.002" izz="0.006"/>
    </inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0 0 0.25" rpy="-0.4 0 0.2"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.12 0 0.01" rpy="0.1 0.1 0.1"/>
      <mass value="1.2"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="0.0003" iyy="0.012" iyz="0.0002" izz="0.011"/>
    </inertial>
  </link>
  <joint name="bracket" type="fixed">
    <parent link="l3"/>
    <child link="l3b"/>
    <origin xyz="0.25 0 0" rpy="0 0 0.6"/>
  </joint>
  <link name="l3b">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0006"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3b"/>
    <child link="l4"/>
    <origin xyz="0.05 0.01 0" rpy="0 -0.3 0"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" effort="20" velocity="3"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.1 0.02 -0.01" rpy="0.2 0 -0.1"/>
      <mass value="0.9"/>
      <inertia ixx="0.002" ixy="-0.0002" ixz="0.0001" iyy="0.006" iyz="0.0001" izz="0.0055"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="l4"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0.03" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="side_joint" type="revolute">
    <parent link="l2"/>
    <child link="side"/>
    <origin xyz="0.08 0 0.12" rpy="0 0 1.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="side">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0.4 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.003" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="l1"><material>Gazebo/Grey</material></gazebo>
</robot>
"#;

// the Panda (robots/panda.urdf), tip panda_hand, fingers locked at 0; Pinocchio 4.1.0
const PANDA_X: [f64; 3] = [0.3273579749249175, 0.22285804623307215, 0.7102893352415944];
const PANDA_POINT: [f64; 3] = [
    -0.12201984499648436,
    -0.04632054410152035,
    0.6227414922713652,
];
const PANDA_J6: [f64; 42] = [
    -0.22285804623307215,
    0.3754044600803638,
    -0.20520055312031338,
    -0.10169732392611613,
    -0.03266895829796459,
    0.07205642743388394,
    -2.0816681711721685e-17,
    0.3273579749249175,
    0.03766608340157899,
    0.4821494983935484,
    0.0495204705028498,
    0.0752437115228799,
    0.0013631561232338232,
    2.42861286636753e-17,
    0.0,
    -0.34797122876995684,
    -0.10675323662544621,
    0.480910469730418,
    0.019028807429320532,
    0.11831742505163437,
    1.734723475976807e-18,
    0.0,
    -0.09983341664682815,
    -0.5618216129209471,
    0.33805935640772133,
    0.9203483550547502,
    0.3879559230922833,
    0.25729928786168527,
    0.0,
    0.9950041652780258,
    -0.056370187302942104,
    -0.9262140810118962,
    0.3624078138223616,
    -0.8935468126808025,
    0.3404272041826387,
    1.0,
    2.220446049250313e-16,
    0.8253356149096783,
    0.16686326042747093,
    0.1470356481555137,
    -0.22597410313041072,
    -0.9043817750918368,
];
const PANDA_JF: [f64; 21] = [
    0.04632054410152035,
    0.28829399166387926,
    0.02189721256020831,
    0.024306738215629165,
    0.0,
    0.0,
    0.0,
    -0.12201984499648436,
    0.028925883117800914,
    0.06207570871666343,
    0.004132189756375734,
    0.0,
    0.0,
    0.0,
    0.0,
    0.12603459219667587,
    0.019145601281364198,
    -0.0263079357824626,
    0.0,
    0.0,
    0.0,
];
const PANDA_H: [f64; 49] = [
    0.684181960212447,
    -0.4101599364141302,
    0.7650904590258443,
    0.1776437044335515,
    0.04855559888073323,
    -0.03321521661495688,
    -0.0074828511415729465,
    -0.4101599364141302,
    2.02883438990401,
    -0.22786332002413115,
    -0.966508793959985,
    -0.02844593408929255,
    -0.0754374246087852,
    0.002903338365609835,
    0.7650904590258443,
    -0.22786332002413115,
    1.365176066411648,
    -0.016929632628176778,
    0.0336771251748483,
    -0.06674082677079915,
    -0.007170205371404837,
    0.1776437044335515,
    -0.966508793959985,
    -0.016929632628176778,
    0.9962046647839078,
    0.04376936437907243,
    0.13474349569153365,
    -0.0038431886295815605,
    0.04855559888073323,
    -0.02844593408929255,
    0.0336771251748483,
    0.04376936437907243,
    0.03735693753391236,
    -0.0011007623756555563,
    0.00017213685413475384,
    -0.03321521661495688,
    -0.0754374246087852,
    -0.06674082677079915,
    0.13474349569153365,
    -0.0011007623756555563,
    0.05338455754529809,
    -0.0006390450734535602,
    -0.0074828511415729465,
    0.002903338365609835,
    -0.007170205371404837,
    -0.0038431886295815605,
    0.00017213685413475384,
    -0.0006390450734535602,
    0.006684151967360946,
];
const PANDA_G: [f64; 7] = [
    8.881784197001252e-16,
    -7.341967963951674,
    -5.634576324260849,
    21.11495729542979,
    0.8602761264022798,
    2.7028234431316207,
    -0.009127478112744612,
];
const PANDA_CORIOLIS: [f64; 7] = [
    0.10233709492838106,
    -0.5534960330180931,
    -0.08988133481919114,
    -0.006088068404736191,
    0.0034791084686993656,
    -0.035084109049114076,
    -0.0011927116112090685,
];
const PANDA_QDD: [f64; 7] = [
    21.670394436364322,
    -3.5282886729539644,
    -6.961424076381525,
    -28.67231358474658,
    -21.442677315165643,
    25.734058239383817,
    21.086996574156863,
];
const PANDA_S: [f64; 1] = [0.06612296108140077];
const PANDA_PSI_PINV: [f64; 1] = [0.9388628256727868];
const PANDA_PSI_DYN: [f64; 1] = [0.29255274077216387];
const PANDA_DAMPING: [f64; 7] = [0.003, 0.003, 0.003, 0.003, 0.003, 0.003, 0.003];
// the Panda (robots/panda.urdf), tip panda_hand, fingers locked at 0; Pinocchio 4.1.0
const READY_X: [f64; 3] = [
    0.30689058567481214,
    -2.367970085535718e-16,
    0.5902822047705315,
];
const READY_POINT: [f64; 3] = [
    -0.16510938736458833,
    -6.256819046896912e-17,
    0.6147820792812956,
];
const READY_J6: [f64; 42] = [
    2.367970085535718e-16,
    0.2572822047705315,
    1.345583020365414e-16,
    0.024499874510764075,
    5.735876264743069e-17,
    0.10699999999999998,
    1.8488927466117464e-32,
    0.30689058567481214,
    6.814339885137514e-17,
    0.39893041161655896,
    3.571828392916862e-17,
    0.10700002875794516,
    -2.5506266570986067e-17,
    2.314722976213731e-17,
    -0.0,
    -0.30689058567481214,
    9.786709800884916e-17,
    0.47199997303940044,
    -1.4060061517560544e-17,
    0.088,
    -7.268659365470585e-33,
    0.0,
    0.0,
    -0.7071066656470943,
    -3.1401844042693054e-16,
    0.9999999999999465,
    -3.140184404269306e-16,
    2.1632925011343284e-16,
    0.0,
    1.0,
    6.503533340174576e-17,
    -1.0,
    -5.360630152953315e-16,
    -1.0,
    -3.1401854304657114e-16,
    1.0,
    2.220446049250313e-16,
    0.7071068967259818,
    9.197393812153978e-17,
    3.267948967544676e-07,
    9.197393812153978e-17,
    -0.9999999999999999,
];
const READY_JF: [f64; 21] = [
    6.256819046896912e-17,
    0.28178207928129556,
    1.2953260667610887e-17,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.16510938736458833,
    -3.666164868678397e-17,
    0.0825,
    -0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.16510938736458833,
    5.365415005644027e-18,
    0.0,
    0.0,
    0.0,
    0.0,
];
const READY_H: [f64; 49] = [
    0.5300503963915363,
    -0.022557079577430857,
    0.4838520961143967,
    0.0015738595083876223,
    0.053980270851650275,
    0.001663941405078688,
    -0.006801153405294605,
    -0.022557079577430857,
    1.553531154738393,
    -0.019396513542482743,
    -0.6964005769806213,
    -0.012798945387768976,
    -0.04177598130504864,
    0.0003834024433359951,
    0.4838520961143967,
    -0.019396513542482743,
    0.9844021782664836,
    -0.014317976998918434,
    0.04848964775808282,
    0.0005967741908621039,
    -0.005052462291329046,
    0.0015738595083876223,
    -0.6964005769806213,
    -0.014317976998918434,
    0.9561123639761899,
    0.023467028680614163,
    0.1290941876488878,
    -0.0013015555456909725,
    0.053980270851650275,
    -0.012798945387768976,
    0.04848964775808282,
    0.023467028680614163,
    0.04338146104196226,
    0.0008199762003205104,
    0.00020522215919691988,
    0.001663941405078688,
    -0.04177598130504864,
    0.0005967741908621039,
    0.1290941876488878,
    0.0008199762003205104,
    0.05425724444316976,
    -0.0015703723077640486,
    -0.006801153405294605,
    0.0003834024433359951,
    -0.005052462291329046,
    -0.0013015555456909725,
    0.00020522215919691988,
    -0.0015703723077640486,
    0.006684151967360946,
];
const READY_G: [f64; 7] = [
    -5.551115123125783e-17,
    -3.987818678548092,
    -0.6440002148692152,
    22.021018777058607,
    0.6338461861009123,
    2.278164535327047,
    -6.317454162948e-18,
];
const READY_CORIOLIS: [f64; 7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const READY_QDD: [f64; 7] = [
    -0.5312923412172452,
    -4.919710094727362,
    0.36709401645543394,
    -30.09946249795914,
    -0.019382314190515837,
    25.858731883291437,
    0.2338738923863557,
];
const READY_S: [f64; 1] = [0.04240459043315091];
const READY_PSI_PINV: [f64; 1] = [0.9833378225597562];
const READY_PSI_DYN: [f64; 1] = [0.15281162831530345];
const READY_DAMPING: [f64; 7] = [0.003, 0.003, 0.003, 0.003, 0.003, 0.003, 0.003];
// MIXED_URDF, tip tool, side_joint locked at 0; Pinocchio 4.1.0
const MIXED_X: [f64; 3] = [0.6552532854386519, 0.1430325705601262, 0.5600522928076634];
const MIXED_POINT: [f64; 3] = [0.6986911216729962, -0.07905511060585452, 0.5396781610466838];
const MIXED_J6: [f64; 24] = [
    -0.37450914576649996,
    0.9842680540947022,
    -0.27762359556988114,
    -0.17749298556133114,
    0.5000284748194348,
    0.10111806151669903,
    -0.056064437322742744,
    -0.08117141282186603,
    0.1400540643186698,
    -0.14488455861041089,
    -0.1851677426446914,
    0.04723813943231996,
    0.15934507930797792,
    0.0,
    -0.42303290879583433,
    0.2153767959960708,
    -0.15379199798896426,
    0.0,
    0.819759929242199,
    0.09466833822026863,
    0.9751703272018158,
    0.0,
    0.3860528674735628,
    0.971931448963907,
];
const MIXED_JF: [f64; 12] = [
    -0.15480245062556655,
    0.9842680540947022,
    -0.2085879062359518,
    0.0,
    0.5456342814343036,
    0.10111806151669903,
    -0.04791406431066393,
    0.0,
    0.1113458767727489,
    -0.14488455861041089,
    -0.126825942431225,
    0.0,
];
const MIXED_H: [f64; 16] = [
    1.2158201468674261,
    -0.4800368301112887,
    0.02902498104029034,
    0.005875605191715606,
    -0.4800368301112887,
    5.3,
    -0.44727705555553077,
    -0.13186038382755227,
    0.02902498104029034,
    -0.44727705555553077,
    0.17275053181445316,
    0.03227484488645055,
    0.005875605191715606,
    -0.13186038382755227,
    0.03227484488645055,
    0.027617516609879517,
];
const MIXED_G: [f64; 4] = [
    4.571051657834218,
    -7.532982855831092,
    -3.4324461738236947,
    0.34129276212600157,
];
const MIXED_CORIOLIS: [f64; 4] = [
    -0.4540933844646817,
    -0.7573249798178896,
    0.11347120878425354,
    0.05821953423027271,
];
const MIXED_QDD: [f64; 4] = [
    -1.4917324031003856,
    5.504338171614542,
    13.14163455443471,
    14.878689757933577,
];
const MIXED_S: [f64; 1] = [0.44715462303435727];
const MIXED_PSI_PINV: [f64; 1] = [1.1724427942297635];
const MIXED_PSI_DYN: [f64; 1] = [0.9579649893823076];
const MIXED_DAMPING: [f64; 4] = [0.7, 3.0, 0.2, 0.0];

/// One configuration of the comparison.
struct Case<'a> {
    q: &'a [f64],
    qd: &'a [f64],
    tau: &'a [f64],
    link: &'a str,
    point: [f64; 3],
    force: [f64; 3],
}

/// Pinocchio's numbers for a case.
struct Expected<'a> {
    x: &'a [f64],
    point: &'a [f64],
    j6: &'a [f64],
    jf: &'a [f64],
    h: &'a [f64],
    g: &'a [f64],
    coriolis: &'a [f64],
    qdd: &'a [f64],
    s: f64,
    psi_pinv: f64,
    psi_dyn: f64,
    damping: &'a [f64],
}

fn agree(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: sizes");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
            "{what}[{i}]: forcesweep {a} vs Pinocchio {b} (difference {:e})",
            a - b
        );
    }
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

fn check(arm: &SpatialArm, c: &Case, e: &Expected) {
    let chain = &arm.chain;
    let pos = Arm {
        chain: chain.clone(),
        task: Task::Position,
    };
    let pose = Arm {
        chain: chain.clone(),
        task: Task::Pose,
    };
    let link = chain.link(c.link).expect("the force link");
    let at = chain
        .link_point(link, DVec3::from_array(c.point))
        .expect("a moving link");
    agree("x", pos.tip(c.q).as_slice(), e.x);
    agree("A_F", pos.point(c.q, at).as_slice(), e.point);
    agree("J (6×n)", &row_major(&pose.jacobian(c.q)), e.j6);
    let jf = pos.point_jacobian(c.q, at);
    agree("J_F", &row_major(&jf), e.jf);
    let h = pos.inertia(c.q);
    agree("H", &row_major(&h), e.h);
    agree("g", pos.gravity(c.q).as_slice(), e.g);
    agree("h", pos.coriolis(c.q, c.qd).as_slice(), e.coriolis);
    let damping: Vec<f64> = chain.joints.iter().map(|j| j.damping).collect();
    agree("damping", &damping, e.damping);
    let f = ChainForce {
        at,
        force: DVec3::from_array(c.force),
    };
    let qdd = pos
        .forward_dynamics(c.q, c.qd, &DVector::from_column_slice(c.tau), &[f])
        .unwrap();
    agree("q̈", qdd.as_slice(), e.qdd);
    let j = pos.jacobian(c.q);
    agree("s", &[sensitivity(&j, &h, &jf).unwrap()], &[e.s]);
    let psi_of = |inv| psi(&generalized(&inv, &j, &h).unwrap(), &jf);
    agree("ψ (J⁺)", &[psi_of(Inverse::Pinv)], &[e.psi_pinv]);
    agree("ψ (J̄)", &[psi_of(Inverse::Dyn)], &[e.psi_dyn]);
}

fn the_panda_agrees_with_pinocchio_at_a_general_configuration() {
    let arm = forcesweep::model::load_spatial("panda", None).unwrap();
    assert_eq!(arm.chain.n(), 7);
    let c = Case {
        q: &[0.1, -0.6, 0.3, -2.0, 0.4, 1.8, -0.5],
        qd: &[0.3, -0.2, 0.5, 0.1, -0.4, 0.25, 0.6],
        tau: &[1.0, -2.0, 0.5, 3.0, -0.3, 0.2, 0.1],
        link: "panda_link4",
        point: [0.02, -0.03, 0.05],
        force: [10.0, -20.0, 30.0],
    };
    let e = Expected {
        x: &PANDA_X,
        point: &PANDA_POINT,
        j6: &PANDA_J6,
        jf: &PANDA_JF,
        h: &PANDA_H,
        g: &PANDA_G,
        coriolis: &PANDA_CORIOLIS,
        qdd: &PANDA_QDD,
        s: PANDA_S[0],
        psi_pinv: PANDA_PSI_PINV[0],
        psi_dyn: PANDA_PSI_DYN[0],
        damping: &PANDA_DAMPING,
    };
    check(&arm, &c, &e);
}

#[allow(clippy::approx_constant)] // the issue's six-digit angles, as the command line gives them
fn the_panda_agrees_with_pinocchio_at_the_done_when_configuration() {
    // the issue's `eval --arm panda --q 0,-0.785398,0,-2.356194,0,1.570796,0.785398 --at panda_link4:0,0,0`,
    // at rest under 50 N along +z
    let arm = forcesweep::model::load_spatial("panda", Some("panda_hand")).unwrap();
    let c = Case {
        q: &[0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398],
        qd: &[0.0; 7],
        tau: &[0.0; 7],
        link: "panda_link4",
        point: [0.0, 0.0, 0.0],
        force: [0.0, 0.0, 50.0],
    };
    let e = Expected {
        x: &READY_X,
        point: &READY_POINT,
        j6: &READY_J6,
        jf: &READY_JF,
        h: &READY_H,
        g: &READY_G,
        coriolis: &READY_CORIOLIS,
        qdd: &READY_QDD,
        s: READY_S[0],
        psi_pinv: READY_PSI_PINV[0],
        psi_dyn: READY_PSI_DYN[0],
        damping: &READY_DAMPING,
    };
    check(&arm, &c, &e);
}

fn a_urdf_with_every_joint_type_agrees_with_pinocchio() {
    let arm =
        forcesweep::model::load::urdf::from_str(MIXED_URDF, "mixed.urdf", Some("tool")).unwrap();
    let kinds: Vec<String> = arm
        .chain
        .joints
        .iter()
        .map(|j| format!("{} {:?} {}", j.name, j.kind, j.continuous))
        .collect();
    assert_eq!(
        kinds,
        [
            "j1 Revolute false",
            "slide Prismatic false",
            "spin Revolute true",
            "j4 Revolute false"
        ]
    );
    assert_eq!(arm.root, "world");
    // the off-chain link rides on the prismatic joint's body, the bracket on the continuous joint's
    assert_eq!(arm.chain.link("side").unwrap().body, Some(1));
    assert_eq!(arm.chain.link("l3b").unwrap().body, Some(2));
    assert_eq!(arm.chain.link("base").unwrap().body, None);
    let c = Case {
        q: &[0.4, 0.15, -0.7, 0.9],
        qd: &[0.5, -0.1, 0.8, -0.6],
        tau: &[2.0, 10.0, -1.0, 0.5],
        link: "l3b",
        point: [0.01, 0.02, -0.03],
        force: [5.0, -3.0, 8.0],
    };
    let e = Expected {
        x: &MIXED_X,
        point: &MIXED_POINT,
        j6: &MIXED_J6,
        jf: &MIXED_JF,
        h: &MIXED_H,
        g: &MIXED_G,
        coriolis: &MIXED_CORIOLIS,
        qdd: &MIXED_QDD,
        s: MIXED_S[0],
        psi_pinv: MIXED_PSI_PINV[0],
        psi_dyn: MIXED_PSI_DYN[0],
        damping: &MIXED_DAMPING,
    };
    check(&arm, &c, &e);
}

crate::common::tests!(
    cpu: [
        the_panda_agrees_with_pinocchio_at_a_general_configuration,
        the_panda_agrees_with_pinocchio_at_the_done_when_configuration,
        a_urdf_with_every_joint_type_agrees_with_pinocchio,
    ],
    gpu: [
    ],
);
