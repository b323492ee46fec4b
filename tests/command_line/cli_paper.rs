//! End-to-end: `forcesweep paper` writes every figure and the index; `render` and `sweep --png` draw a sweep.

use crate::common;

use std::path::Path;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_cli(args)
}

fn png_size(p: &Path) -> (u32, u32) {
    let img = image::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (img.width(), img.height())
}

const FIGURES: &[&str] = &[
    "fig2_decomposition.png",
    "fig3_lemma2.png",
    "fig5_lemma3.png",
    "fig6_polar_pinv.png",
    "fig7_psi.png",
    "fig7_psi_pinv_optimum.png",
    "fig7_psi_dyn_optimum.png",
    "fig8_polar_dyn.png",
    "fig9_s.png",
    "fig10_maps.png",
    "fig10_spread.png",
    "fig10_optima.png",
    "hold/fig11_run.png",
    "hold/fig12_path.png",
    "line/fig13_line.png",
    "line/fig13_lengths.png",
];

fn paper_writes_every_figure_and_an_index_that_shows_them() {
    let gpu = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    let mut args = vec![
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--grid",
        "64",
        "--body",
        "2",
    ];
    if !gpu {
        args.push("--cpu");
    }
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    // both sweeps on the grid the figures state (the body sweep follows --grid), and the index says so
    for (dir, what) in [("sweep", "sweep/ (64² cells"), ("body", "body/ (64² cells")] {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(dir).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["input"]["shape"], serde_json::json!([64, 64]), "{dir}");
        assert!(index.contains(what), "index.html names {what}");
    }
    for f in FIGURES {
        let (w, h) = png_size(&out.join(f));
        assert!(w >= 600 && h >= 400, "{f}: {w}×{h}");
        assert!(
            index.contains(&format!("src=\"{f}\"")),
            "index.html shows {f}"
        );
    }
    // the numbers behind the figures are in the index and in the sweeps' summaries
    assert!(index.contains("minimum") && index.contains("argmin"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep/summary.json")).unwrap())
            .unwrap();
    let min = s["results"][1]["minus"]["s"]["min"].as_f64().unwrap();
    assert!(
        index.contains(&format!("{min:.6}")),
        "the s minimum {min:.6} is quoted"
    );
    // Fig. 12: the balance point is a rest state, away from the valley of s, and above it in s
    let rows = index_rows(&index);
    let rest = row(&rows, "balance: ‖q̇‖ and the motion in the last second");
    let qd: f64 = rest.split(' ').next().unwrap().parse().unwrap();
    assert!(qd < 1e-6, "the continued hold run is at rest: {rest}");
    let dist: f64 = row(&rows, "distance balance → valley in (q1, q2)")
        .trim_end_matches(" rad")
        .parse()
        .unwrap();
    let s_bal: f64 = row(&rows, "balance: s").parse().unwrap();
    let s_val: f64 = row(&rows, "valley: (q1, q2) and s")
        .rsplit(", ")
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        dist > 0.2 && s_val < s_bal,
        "balance {s_bal} vs valley {s_val}, {dist} rad apart"
    );
    // Fig. 13 over run lengths: the 4 s row is the 4 s runs' maximum error (line/summary.json)
    let pair: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("line/summary.json")).unwrap())
            .unwrap();
    let four = row(&rows, "run of 4 s: max ‖e‖ without / with, ratio");
    for (k, name) in ["without", "with"].iter().enumerate() {
        let want = pair["runs"][name]["max_e_norm"].as_f64().unwrap();
        let got: f64 = four
            .split(" / ")
            .nth(k)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .trim_end_matches(" m")
            .parse()
            .unwrap();
        assert!((got - want).abs() < 6e-6, "{name}: {got} against {want}");
    }
    // refuses to overwrite without --overwrite
    let (code, _, err) = run(&args);
    assert_eq!(code, 1);
    assert!(err.contains("--overwrite"), "{err}");
}

fn render_and_sweep_png_draw_every_field() {
    let gpu = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let mut args = vec![
        "sweep",
        "--target",
        "0,2.2",
        "--at",
        "2:1",
        "--grid",
        "48",
        "--png",
        "--out",
        dir.to_str().unwrap(),
    ];
    if !gpu {
        args.push("--cpu");
    }
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    for b in ["plus", "minus"] {
        for m in ["psi_pinv", "psi_dyn", "psi_f_pinv", "psi_f_dyn", "s"] {
            assert_eq!(png_size(&dir.join(format!("{b}_{m}_p0.png"))), (1000, 600));
        }
        assert_eq!(
            png_size(&dir.join(format!("panel_psi_{b}_p0.png"))),
            (1200, 600)
        );
    }
    let again = tmp.path().join("r");
    let mut args = vec![
        "render",
        dir.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "--cmap",
        "magma",
        "--log",
    ];
    if !gpu {
        args.push("--cpu");
    }
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 12, "{out}");
    let (code, _, err) = run(&["render", dir.to_str().unwrap(), "--cmap", "jet", "--cpu"]);
    assert_eq!(code, 1);
    assert!(err.contains("--cmap"), "{err}");
    let (code, _, err) = run(&["render", tmp.path().to_str().unwrap(), "--cpu"]);
    assert_eq!(code, 1);
    assert!(err.contains("summary.json"), "{err}");
}

/// The rows of index.html's tables: (key, value), HTML entities undone.
fn index_rows(index: &str) -> Vec<(String, String)> {
    let un = |s: &str| {
        s.replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&")
    };
    index
        .split("<tr><td>")
        .skip(1)
        .filter_map(|r| {
            let (k, rest) = r.split_once("</td><td>")?;
            let (v, _) = rest.split_once("</td></tr>")?;
            Some((un(k), un(v)))
        })
        .collect()
}

fn row<'a>(rows: &'a [(String, String)], key: &str) -> &'a str {
    rows.iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("index.html has no row {key:?}"))
}

/// The numbers of a row "min A, mean B, max C, range D".
fn spread_row(v: &str) -> Vec<f64> {
    v.split(", ")
        .map(|p| p.rsplit(' ').next().unwrap().parse::<f64>().unwrap())
        .collect()
}

/// An .npy f32 field as numpy writes it (little-endian, C order), read without the library.
fn npy_f32(path: &Path) -> Vec<f32> {
    let b = std::fs::read(path).unwrap();
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert!(std::str::from_utf8(&b[10..10 + hl])
        .unwrap()
        .contains("'<f4'"));
    b[10 + hl..]
        .chunks(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Spearman's rank correlation over the cells where both are finite (mean ranks for ties), written here.
fn spearman(a: &[f32], b: &[f32]) -> f64 {
    let pairs: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(&x, &y)| (x as f64, y as f64))
        .collect();
    let rank = |v: Vec<f64>| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].partial_cmp(&v[j]).unwrap());
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let j = (i..idx.len())
                .take_while(|&k| v[idx[k]] == v[idx[i]])
                .last()
                .unwrap();
            for &k in &idx[i..=j] {
                r[k] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        r
    };
    let ra = rank(pairs.iter().map(|p| p.0).collect());
    let rb = rank(pairs.iter().map(|p| p.1).collect());
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// s at every cell of a `grid`² linspace grid over (q1, q2) ∈ [−π, π]² on the elbow-minus branch with the tip
/// at [0, 2.2], for A_F at `dist` on `link` (from 0): the planar two-link closure and s = σ_max(J H⁻¹ J_Fᵀ)
/// written out here (J and J_F from the link directions, H from the library), NaN outside 𝒜.
fn s_grid(grid: usize, link: usize, dist: f64) -> Vec<f64> {
    use forcesweep::cpu::dynamics::inertia;
    let model = forcesweep::model::Model::paper();
    let pi = std::f64::consts::PI;
    let mut out = Vec::with_capacity(grid * grid);
    for i in 0..grid {
        for j in 0..grid {
            let at = |k: usize| -pi + 2.0 * pi * k as f64 / (grid - 1) as f64;
            let (q1, q2) = (at(i), at(j));
            let p2 = (q1.cos() + (q1 + q2).cos(), q1.sin() + (q1 + q2).sin());
            let (rx, ry) = (0.0 - p2.0, 2.2 - p2.1);
            let c = (rx * rx + ry * ry - 2.0) / 2.0;
            if c.abs() > 1.0 {
                out.push(f64::NAN);
                continue;
            }
            let q4 = -c.acos();
            let q3 = ry.atan2(rx) - q4.sin().atan2(1.0 + q4.cos()) - (q1 + q2);
            let q = [q1, q2, q3, q4];
            let th: Vec<f64> = (0..4).map(|k| q[..=k].iter().sum()).collect();
            // column k of the Jacobian of the point at distance d along link l: sum over links k..=l of ẑ × segment
            let col = |k: usize, l: usize, d: f64| -> (f64, f64) {
                let mut v = (0.0, 0.0);
                for (m, t) in th.iter().enumerate().take(l + 1).skip(k) {
                    let len = if m == l { d } else { 1.0 };
                    v.0 -= len * t.sin();
                    v.1 += len * t.cos();
                }
                v
            };
            let j_tip = nalgebra::DMatrix::from_fn(2, 4, |r, k| {
                let v = col(k, 3, 1.0);
                if r == 0 {
                    v.0
                } else {
                    v.1
                }
            });
            let jf = nalgebra::DMatrix::from_fn(2, 4, |r, k| {
                if k > link {
                    return 0.0;
                }
                let v = col(k, link, dist);
                if r == 0 {
                    v.0
                } else {
                    v.1
                }
            });
            let h = inertia(&model, &q);
            let d = &j_tip * h.clone().cholesky().unwrap().solve(&jf.transpose());
            out.push(d.singular_values().max());
        }
    }
    out
}

fn fig10_spread_and_fig9_correlations_come_from_the_stated_grid() {
    let gpu = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    let mut args = vec![
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--grid",
        "48",
        "--body",
        "2",
    ];
    if !gpu {
        args.push("--cpu");
    }
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    let rows = index_rows(&index);
    assert!(
        index.contains("body/ (48² cells"),
        "the spread's grid is named"
    );
    // Fig. 10's spread: min and max of s over 𝒜 at each point, recomputed here on the 48² grid (f32 sweep
    // against f64: 2·10⁻⁴ relative; the index quotes 5 decimals)
    let mut ranges = Vec::new();
    for (link, dist) in [
        (0, 0.5),
        (0, 1.0),
        (1, 0.5),
        (1, 1.0),
        (2, 0.5),
        (2, 1.0),
        (3, 0.5),
        (3, 1.0),
    ] {
        let s = s_grid(48, link, dist);
        let f: Vec<f64> = s.iter().copied().filter(|v| v.is_finite()).collect();
        let (lo, hi) = f
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        let x = link as f64 + dist;
        let got = spread_row(row(&rows, &format!("A_F at {x:.3} m")));
        for (g, w, what) in [(got[0], lo, "min"), (got[2], hi, "max")] {
            assert!(
                (g - w).abs() <= 2e-4 * w + 6e-6,
                "A_F at {x} m: {what} {g} against {w} recomputed at 48²"
            );
        }
        ranges.push((x, hi - lo));
    }
    // the caption's largest range is the recomputed one
    let (x, r) = ranges
        .iter()
        .copied()
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let claim = format!("largest, {r:.4}, for A_F at {x:.3} m");
    let claim_lo = format!("largest, {:.4}, for A_F at {x:.3} m", r - 1e-4);
    let claim_hi = format!("largest, {:.4}, for A_F at {x:.3} m", r + 1e-4);
    assert!(
        index.contains(&claim) || index.contains(&claim_lo) || index.contains(&claim_hi),
        "the caption names the largest range {claim}"
    );
    // a grid artefact check: at 24² the same numbers differ, so the test could tell the grids apart
    let coarse = s_grid(24, 1, 1.0)
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let fine = spread_row(row(&rows, "A_F at 2.000 m"))[0];
    assert!(
        (coarse - fine).abs() > 1e-4,
        "24² and 48² minima differ ({coarse}, {fine})"
    );
    // Fig. 9: the rank correlations of s with ψ, from the maps sweep's fields at 48²
    let f = |m: &str| npy_f32(&out.join(format!("sweep/minus_{m}_p1.npy")));
    let s = f("s");
    assert_eq!(s.len(), 48 * 48);
    for (m, key) in [
        ("psi_dyn", "rank correlation of s with ψ, J̄"),
        ("psi_pinv", "rank correlation of s with ψ, J⁺"),
    ] {
        let want = spearman(&s, &f(m));
        let got: f64 = row(&rows, key).parse().unwrap();
        assert!((got - want).abs() < 1e-4, "{key}: {got} against {want}");
    }
}

fn the_lemma_configurations_satisfy_their_lemmas() {
    use forcesweep::cpu::dynamics::inertia;
    use forcesweep::cpu::kinematics::{jacobian, point_jacobian, tip, BodyPoint};
    use forcesweep::paper::lemmas::{lemma2_configuration, lemma3_configuration};
    use nalgebra::{DMatrix, DVector, Vector2};
    let model = forcesweep::model::Model::paper();
    let at = BodyPoint::end_of(&model, 1);
    let mut found = (0, 0);
    // the paper's case and other targets and force directions
    for (tx, ty) in [(0.0, 2.2), (1.0, 1.5), (-0.8, 2.5), (0.5, -1.0)] {
        for deg in [-60.0f64, 0.0, 35.0, 90.0, 150.0] {
            let target = Vector2::new(tx, ty);
            let f0 = Vector2::new(deg.to_radians().cos(), deg.to_radians().sin()) * 100.0;
            let f = DVector::from_column_slice(f0.as_slice());
            let checks = |q: &[f64]| -> (DVector<f64>, Vec<DVector<f64>>, Vec<DVector<f64>>) {
                assert!(
                    (tip(&model, q) - target).norm() < 1e-12,
                    "the tip is on the target"
                );
                let (j, jf, h) = (
                    jacobian(&model, q),
                    point_jacobian(&model, q, at),
                    inertia(&model, q),
                );
                let tau_f = jf.transpose() * &f;
                let mut feq = Vec::new();
                let mut taueq = Vec::new();
                let hinv = h.try_inverse().unwrap();
                for js in [
                    j.transpose() * (&j * j.transpose()).try_inverse().unwrap(),
                    &hinv * j.transpose() * (&j * &hinv * j.transpose()).try_inverse().unwrap(),
                ] {
                    let n = DMatrix::identity(4, 4) - &js * &j;
                    feq.push(js.transpose() * &tau_f);
                    taueq.push(n.transpose() * &tau_f);
                }
                (tau_f, feq, taueq)
            };
            if let Some(q) = lemma2_configuration(&model, target, 1, f0) {
                found.0 += 1;
                let (tau_f, feq, taueq) = checks(&q);
                assert!(tau_f.norm() < 1e-10, "Lemma 2: J_Fᵀ F₀ = {tau_f}");
                for v in feq.iter().chain(&taueq) {
                    assert!(v.norm() < 1e-9, "Lemma 2: F_eq, τ_eq = {v}");
                }
            }
            if let Some(q) = lemma3_configuration(&model, target, 1, f0) {
                found.1 += 1;
                let (_, feq, taueq) = checks(&q);
                for v in &feq {
                    assert!(
                        (v - &f).norm() < 1e-9 * f.norm(),
                        "Lemma 3: F_eq = {v} ≠ F₀ = {f}"
                    );
                }
                for v in &taueq {
                    assert!(v.norm() < 1e-9 * f.norm(), "Lemma 3: τ_eq = {v}");
                }
            }
        }
    }
    assert!(
        found.0 >= 8 && found.1 >= 8,
        "configurations found: {found:?}"
    );
    // the paper's case has both
    let (t, f0) = (Vector2::new(0.0, 2.2), Vector2::new(50.0, -86.6));
    assert!(
        lemma2_configuration(&model, t, 1, f0).is_some()
            && lemma3_configuration(&model, t, 1, f0).is_some()
    );
}

crate::common::tests!(
    cpu: [
        paper_writes_every_figure_and_an_index_that_shows_them,
        render_and_sweep_png_draw_every_field,
        fig10_spread_and_fig9_correlations_come_from_the_stated_grid,
        the_lemma_configurations_satisfy_their_lemmas,
    ],
    gpu: [
    ],
);
