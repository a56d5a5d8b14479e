//! Grasp contact models (`chaindyn::closed_chain::grasp_contact`): the closed-form contact
//! wrench cone of a rectangular patch against its generators (the friction pyramids at the four
//! corners): every generator satisfies every row, every row is a facet (tight on five
//! independent generators), and on random wrenches the rows agree with membership in the cone
//! spanned by the generators, decided independently by non-negative least squares. Then the
//! margins and bindings of each model on constructed wrenches, and the constructors' checks.

use crate::common;
use chaindyn::closed_chain::grasp_contact::{Binding, GraspContact, MAX_ROWS, POINT_LEVER};
use chaindyn::Vec6;
use common::rng;
use nalgebra::{DMatrix, DVector, Vector3};
use rand::Rng;

/// The cone's generators: at each corner `(±X, ±Y, 0)`, the four edges `(±μ, ±μ, 1)` of the
/// linearised friction pyramid, as wrenches `[f; p × f]` at the patch centre.
fn generators(size: [f64; 2], mu: f64) -> DMatrix<f64> {
    let (x, y) = (0.5 * size[0], 0.5 * size[1]);
    let mut cols = Vec::new();
    for (px, py) in [(x, y), (x, -y), (-x, y), (-x, -y)] {
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let f = Vector3::new(sx * mu, sy * mu, 1.0);
            let tau = Vector3::new(px, py, 0.0).cross(&f);
            cols.push(DVector::from_vec(vec![f.x, f.y, f.z, tau.x, tau.y, tau.z]));
        }
    }
    DMatrix::from_columns(&cols)
}

/// min ‖G x − w‖ over x ≥ 0 (Lawson and Hanson's active-set method); the residual norm.
fn nnls_residual(g: &DMatrix<f64>, w: &DVector<f64>) -> f64 {
    let n = g.ncols();
    let mut x = DVector::zeros(n);
    let mut passive = vec![false; n];
    let tol = 1e-12 * g.norm() * w.norm().max(1.0);
    for _ in 0..10 * n {
        let grad = g.transpose() * (w - g * &x);
        let Some((j, gj)) = (0..n).filter(|&j| !passive[j]).map(|j| (j, grad[j])).max_by(|a, b| a.1.total_cmp(&b.1)) else { break };
        if gj <= tol {
            break;
        }
        passive[j] = true;
        loop {
            let idx: Vec<usize> = (0..n).filter(|&i| passive[i]).collect();
            let gp = g.select_columns(&idx);
            let zp = gp.clone().svd(true, true).solve(w, 1e-14).expect("svd solve");
            let mut z = DVector::zeros(n);
            for (k, &i) in idx.iter().enumerate() {
                z[i] = zp[k];
            }
            if idx.iter().all(|&i| z[i] > 0.0) {
                x = z;
                break;
            }
            let alpha = idx.iter().filter(|&&i| z[i] <= 0.0).map(|&i| x[i] / (x[i] - z[i])).fold(f64::INFINITY, f64::min);
            x += (z - &x) * alpha;
            for &i in &idx {
                if x[i] <= 1e-15 {
                    x[i] = 0.0;
                    passive[i] = false;
                }
            }
        }
    }
    (g * &x - w).norm()
}

fn row_value(rows: &chaindyn::closed_chain::grasp_contact::WrenchRows, i: usize, w: &[f64]) -> f64 {
    (0..6).map(|k| rows.a[i][k] * w[k]).sum::<f64>() - rows.b[i]
}

const PATCHES: [([f64; 2], f64); 4] = [([0.04, 0.04], 0.5), ([0.1, 0.03], 0.8), ([0.02, 0.06], 0.2), ([0.3, 0.3], 1.2)];

#[test]
fn every_generator_satisfies_every_row_and_every_row_is_a_facet() {
    for (size, mu) in PATCHES {
        let c = GraspContact::patch(size, mu).unwrap();
        let rows = c.rows();
        assert_eq!(rows.len, MAX_ROWS);
        let g = generators(size, mu);
        for i in 0..rows.len {
            let mut tight = Vec::new();
            for k in 0..g.ncols() {
                let v = row_value(&rows, i, g.column(k).as_slice());
                assert!(v <= 1e-15, "{size:?} μ {mu}: generator {k} breaks row {i} by {v}");
                if v.abs() <= 1e-15 {
                    tight.push(g.column(k).into_owned());
                }
            }
            let rank = DMatrix::from_columns(&tight).rank(1e-12);
            assert_eq!(rank, 5, "{size:?} μ {mu}: row {i} ({:?}) is tight on a face of rank {rank}, not a facet", rows.kind[i]);
        }
    }
}

#[test]
fn the_rows_agree_with_membership_in_the_cone_of_the_corner_pyramids() {
    let mut r = rng(17);
    let (mut inside, mut outside) = (0, 0);
    for (size, mu) in PATCHES {
        let c = GraspContact::patch(size, mu).unwrap();
        let g = generators(size, mu);
        for _ in 0..1500 {
            // A point of the cone, moved by a random wrench of a random size: about half end
            // up outside.
            let x = DVector::from_fn(16, |_, _| if r.random_bool(0.5) { r.random_range(0.0..1.0) } else { 0.0 });
            let scale = r.random_range(0.0..0.25) * (&g * &x).norm().max(0.1);
            let d = DVector::from_fn(6, |_, _| r.random_range(-1.0..1.0));
            let w = &g * &x + d.normalize() * scale;
            let m = c.margin(&Vec6::from_column_slice(w.as_slice())).margin;
            if m.abs() < 1e-6 {
                continue;
            }
            let resid = nnls_residual(&g, &w) / w.norm();
            if m > 0.0 {
                inside += 1;
                assert!(resid < 1e-9, "{size:?} μ {mu}: margin {m} but the generators miss w = {w} by {resid}");
            } else {
                outside += 1;
                assert!(resid > 1e-9, "{size:?} μ {mu}: margin {m} but w = {w} is a combination of the generators (residual {resid})");
            }
        }
    }
    assert!(inside > 1000 && outside > 1000, "inside {inside}, outside {outside}");
}

fn w(v: [f64; 6]) -> Vec6 {
    Vec6::from_column_slice(&v)
}

#[test]
fn patch_margins_and_bindings() {
    let c = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let m = c.margin(&w([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (1.0, Binding::Slip));
    // Slip: 1 − 3/(0.5·10); the yaw rows have 1 − 0.06/0.2 = 0.7.
    let m = c.margin(&w([3.0, 0.0, 10.0, 0.0, 0.0, 0.0]));
    assert_eq!(m.binding, Binding::Slip);
    assert!((m.margin - 0.4).abs() < 1e-15, "{m:?}");
    // Tilt: the centre of pressure 1.5 cm from the centre of a 2 cm half-width: 1 − 0.15/0.2.
    let m = c.margin(&w([0.0, 0.0, 10.0, 0.15, 0.0, 0.0]));
    assert_eq!(m.binding, Binding::Tilt);
    assert!((m.margin - 0.25).abs() < 1e-15, "{m:?}");
    // Yaw: τ_max = μ(X+Y) f_z = 0.2 N·m for a pure push; 0.3 N·m is outside: 1 − 0.3/0.2.
    let m = c.margin(&w([0.0, 0.0, 10.0, 0.0, 0.0, 0.3]));
    assert_eq!(m.binding, Binding::Yaw);
    assert!((m.margin + 0.5).abs() < 1e-15, "{m:?}");
    // Far outside: clipped at −1. Pulling: separation.
    assert_eq!(c.margin(&w([100.0, 0.0, 1.0, 0.0, 0.0, 0.0])).margin, -1.0);
    let m = c.margin(&w([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (-1.0, Binding::Separation));
    let m = c.margin(&w([0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (-1.0, Binding::Separation));
    // The margin is the largest m for which a·w + m c(w) ≤ b holds row by row.
    let mut r = rng(5);
    let rows = c.rows();
    for _ in 0..200 {
        let x = w([r.random_range(-2.0..2.0), r.random_range(-2.0..2.0), 10.0, r.random_range(-0.1..0.1), r.random_range(-0.1..0.1), r.random_range(-0.1..0.1)]);
        let m = c.margin(&x).margin;
        if m <= -1.0 {
            continue;
        }
        let worst = (0..rows.len).map(|i| rows.slack(i, &x) - m * rows.capacity(i, &x)).fold(f64::INFINITY, f64::min);
        assert!(worst.abs() < 1e-12, "margin {m}: worst row slack {worst}");
    }
}

#[test]
fn point_and_suction_margins_and_bindings() {
    let p = GraspContact::point(0.5).unwrap();
    assert_eq!(p.rows().len, 10);
    let m = p.margin(&w([1.0, -2.0, 10.0, 0.0, 0.0, 0.0]));
    assert_eq!(m.binding, Binding::Slip);
    assert!((m.margin - 0.6).abs() < 1e-15);
    // A moment is outside as soon as it passes POINT_LEVER · f_z.
    let m = p.margin(&w([0.0, 0.0, 10.0, 0.0, 0.0, 0.5 * POINT_LEVER * 10.0]));
    assert_eq!(m.binding, Binding::Yaw);
    assert!((m.margin - 0.5).abs() < 1e-12);
    let m = p.margin(&w([0.0, 0.0, 10.0, 0.01, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (-1.0, Binding::Tilt));

    let s = GraspContact::suction(0.6, 20.0, 1.5, 0.8).unwrap();
    // Pulling with half the pull-off force: 1 − 10/20.
    let m = s.margin(&w([0.0, 0.0, -10.0, 0.0, 0.0, 0.0]));
    assert_eq!(m.binding, Binding::Separation);
    assert!((m.margin - 0.5).abs() < 1e-15);
    // Friction on the preload: |f_x| ≤ 0.6 (f_z + 20) = 12 N at f_z = 0.
    let m = s.margin(&w([9.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(m.binding, Binding::Slip);
    assert!((m.margin - 0.25).abs() < 1e-15);
    let m = s.margin(&w([0.0, 0.0, 5.0, 0.0, 1.2, 0.0]));
    assert_eq!(m.binding, Binding::Tilt);
    assert!((m.margin - 0.2).abs() < 1e-15);
    let m = s.margin(&w([0.0, 0.0, 5.0, 0.0, 0.0, -1.2]));
    assert_eq!(m.binding, Binding::Yaw);
    assert!((m.margin + 0.5).abs() < 1e-15);
    let m = s.margin(&w([0.0, 0.0, -25.0, 0.0, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (-1.0, Binding::Separation));

    let rigid = GraspContact::Rigid;
    assert_eq!(rigid.rows().len, 0);
    let m = rigid.margin(&w([1e6, 0.0, -1e6, 1e3, 0.0, 0.0]));
    assert_eq!((m.margin, m.binding), (f64::INFINITY, Binding::None));
}

#[test]
fn constructors_refuse_figures_that_make_no_sense() {
    for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(GraspContact::patch([bad, 0.04], 0.5).is_err());
        assert!(GraspContact::patch([0.04, bad], 0.5).is_err());
        assert!(GraspContact::patch([0.04, 0.04], bad).is_err());
        assert!(GraspContact::point(bad).is_err());
        assert!(GraspContact::suction(bad, 1.0, 1.0, 1.0).is_err());
        assert!(GraspContact::suction(0.5, bad, 1.0, 1.0).is_err());
        assert!(GraspContact::suction(0.5, 1.0, bad, 1.0).is_err());
        assert!(GraspContact::suction(0.5, 1.0, 1.0, bad).is_err());
    }
    let e = GraspContact::patch([0.04, -1.0], 0.5).unwrap_err();
    assert_eq!(e.to_string(), "grasp contact: patch size b -1 is not positive");
    assert!(GraspContact::Patch { size: [0.04, 0.04], friction: f64::NAN }.check().is_err());
    for name in GraspContact::NAMES {
        let c = match name {
            "rigid" => GraspContact::Rigid,
            "patch" => GraspContact::patch([0.1, 0.1], 0.5).unwrap(),
            "point" => GraspContact::point(0.5).unwrap(),
            _ => GraspContact::suction(0.5, 1.0, 1.0, 1.0).unwrap(),
        };
        assert_eq!(c.name(), name);
    }
    for b in Binding::ALL {
        assert_eq!(Binding::from_name(b.name()), Some(b));
        assert_eq!(Binding::ALL[b.index() as usize], b);
    }
}
