//! The small dense QP solver (`control::qp`) against an independent interior-point solver
//! (clarabel) on random feasible and infeasible programs with fixed seeds, its KKT conditions,
//! and the warm start (same optimum as a cold start).

use chaindyn::control::qp::{Qp, QpStatus};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random program: H = B Bᵀ + 0.1·1, g, rows.
struct Program {
    n: usize,
    h: Vec<Vec<f64>>,
    g: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
}

fn random_program(rng: &mut ChaCha8Rng, feasible: bool) -> Program {
    let n = rng.random_range(2..=7);
    let m = rng.random_range(1..=70);
    random_program_of(rng, feasible, n, m)
}

fn random_program_of(rng: &mut ChaCha8Rng, feasible: bool, n: usize, m: usize) -> Program {
    let bm: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
    let h: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| (0..n).map(|k| bm[i][k] * bm[j][k]).sum::<f64>() + if i == j { 0.1 } else { 0.0 }).collect()).collect();
    let g: Vec<f64> = (0..n).map(|_| rng.random_range(-10.0..10.0)).collect();
    let x0: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let mut a = Vec::new();
    let mut b = Vec::new();
    for _ in 0..m {
        let row: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let ax: f64 = row.iter().zip(&x0).map(|(p, q)| p * q).sum();
        b.push(ax + rng.random_range(0.0..1.0));
        a.push(row);
    }
    if !feasible {
        // Two contradictory rows: r·x ≤ c and −r·x ≤ −c − gap.
        let row: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let c = rng.random_range(-1.0..1.0);
        let gap = rng.random_range(0.1..2.0);
        a.push(row.clone());
        b.push(c);
        a.push(row.iter().map(|v| -v).collect());
        b.push(-c - gap);
    }
    Program { n, h, g, a, b }
}

fn objective(p: &Program, x: &[f64]) -> f64 {
    let n = p.n;
    let mut f = 0.0;
    for i in 0..n {
        f += p.g[i] * x[i];
        for j in 0..n {
            f += 0.5 * x[i] * p.h[i][j] * x[j];
        }
    }
    f
}

fn ours<const N: usize>(p: &Program, qp: &mut Qp<N>) -> QpStatus {
    qp.reset(p.n).unwrap();
    for i in 0..p.n {
        qp.g_mut()[i] = p.g[i];
        for j in 0..p.n {
            qp.h_mut()[i][j] = p.h[i][j];
        }
    }
    for (a, &b) in p.a.iter().zip(&p.b) {
        qp.push_row(a, b).unwrap();
    }
    qp.solve()
}

/// clarabel on min ½xᵀHx + gᵀx, A x ≤ b (x, status).
fn oracle(h: &[Vec<f64>], g: &[f64], a: &[Vec<f64>], b: &[f64]) -> (Vec<f64>, SolverStatus) {
    let n = g.len();
    let triu: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| if j >= i { h[i][j] } else { 0.0 }).collect()).collect();
    let pm = CscMatrix::from(&triu);
    let am = CscMatrix::from(a);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .tol_ktratio(1e-10)
        .max_iter(500)
        .build()
        .unwrap();
    let cones = [NonnegativeConeT(b.len())];
    let mut s = DefaultSolver::new(&pm, g, &am, b, &cones, settings).unwrap();
    s.solve();
    (s.solution.x.clone(), s.solution.status)
}

/// The KKT conditions at our solution: stationarity, primal feasibility, dual feasibility and
/// complementarity, each to `tol` (relative to the problem's scale).
fn check_kkt<const N: usize>(p: &Program, qp: &Qp<N>, tol: f64) {
    let x = qp.x();
    let scale = 1.0 + p.g.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for i in 0..p.n {
        let mut r = p.g[i];
        for j in 0..p.n {
            r += p.h[i][j] * x[j];
        }
        for (k, a) in p.a.iter().enumerate() {
            r += qp.multiplier(k) * a[i];
        }
        assert!(r.abs() <= tol * scale, "stationarity residual {r} in variable {i}");
    }
    for (k, (a, &b)) in p.a.iter().zip(&p.b).enumerate() {
        let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let viol = a.iter().zip(x).map(|(p, q)| p * q).sum::<f64>() - b;
        assert!(viol <= tol * norm * (1.0 + b.abs() / norm), "row {k} violated by {viol}");
        let u = qp.multiplier(k);
        assert!(u >= 0.0, "negative multiplier {u} of row {k}");
        assert!((u * viol).abs() <= tol * scale * (1.0 + u), "complementarity {} of row {k}", u * viol);
    }
}

#[test]
fn feasible_programs_match_clarabel_and_satisfy_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut qp = Qp::new(80);
    let mut active_rows = 0;
    for case in 0..400 {
        let p = random_program(&mut rng, true);
        qp.cold();
        let status = ours(&p, &mut qp);
        assert_eq!(status, QpStatus::Optimal, "case {case}");
        check_kkt(&p, &qp, 1e-9);
        active_rows += qp.active().len();
        let (xc, st) = oracle(&p.h, &p.g, &p.a, &p.b);
        assert_eq!(st, SolverStatus::Solved, "case {case}: clarabel {st:?}");
        let (fo, fc) = (objective(&p, qp.x()), objective(&p, &xc));
        assert!((fo - fc).abs() <= 1e-9 * (1.0 + fc.abs()), "case {case}: objective {fo} vs clarabel {fc}");
        for i in 0..p.n {
            assert!((qp.x()[i] - xc[i]).abs() <= 1e-6 * (1.0 + xc[i].abs()), "case {case}: x[{i}] {} vs {}", qp.x()[i], xc[i]);
        }
    }
    // The programs are not trivial: rows bind.
    assert!(active_rows > 400, "only {active_rows} active rows in all");
}

/// The wide workspace of the k-grasp force programs (`Qp<32>`): programs of 8 to 31 variables
/// and up to 150 rows, against clarabel and the KKT conditions; infeasible ones detected.
#[test]
fn wide_programs_match_clarabel_and_satisfy_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut qp = Qp::<32>::with_rows(160);
    let (mut active_rows, mut compared) = (0, 0);
    for case in 0..120 {
        let n = rng.random_range(8..=31);
        let m = rng.random_range(n..=150);
        let p = random_program_of(&mut rng, true, n, m);
        qp.cold();
        assert_eq!(ours(&p, &mut qp), QpStatus::Optimal, "case {case}");
        check_kkt(&p, &qp, 1e-9);
        active_rows += qp.active().len();
        let fo = objective(&p, qp.x());
        // At these sizes clarabel sometimes stops short of its 1e-12 tolerances
        // (InsufficientProgress); the programs it solves are compared.
        let (xc, st) = oracle(&p.h, &p.g, &p.a, &p.b);
        if st == SolverStatus::Solved {
            let fc = objective(&p, &xc);
            assert!((fo - fc).abs() <= 1e-9 * (1.0 + fc.abs()), "case {case}: objective {fo} vs clarabel {fc}");
            compared += 1;
        }
        // Warm-started again: the same optimum.
        assert_eq!(ours(&p, &mut qp), QpStatus::Optimal);
        assert!((objective(&p, qp.x()) - fo).abs() <= 1e-12 * (1.0 + fo.abs()));
    }
    assert!(active_rows > 8 * 120, "only {active_rows} active rows in all");
    println!("wide programs: {compared} of 120 compared with clarabel");
    assert!(compared >= 100, "clarabel solved only {compared} of 120");
    for case in 0..30 {
        let n = rng.random_range(8..=31);
        let p = random_program_of(&mut rng, false, n, 40);
        qp.cold();
        match ours(&p, &mut qp) {
            QpStatus::Infeasible { violation } => assert!(violation > 0.0, "case {case}"),
            other => panic!("case {case}: {other:?}"),
        }
    }
    // Sizes: at most 31 variables.
    assert_eq!(qp.reset(32), Err(chaindyn::control::qp::QpSizeError::Variables { n: 32, max: 31 }));
}

#[test]
fn infeasible_programs_are_detected_with_the_least_violating_point() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut qp = Qp::new(80);
    let mut solved = 0;
    for case in 0..200 {
        let p = random_program(&mut rng, false);
        qp.cold();
        let status = ours(&p, &mut qp);
        let QpStatus::Infeasible { violation } = status else { panic!("case {case}: {status:?}") };
        let (_, st) = oracle(&p.h, &p.g, &p.a, &p.b);
        assert!(matches!(st, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible), "case {case}: clarabel {st:?}");
        // The least largest violation of the unit-norm rows: an LP in (x, s) for clarabel.
        let n = p.n;
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (row, &bi) in p.a.iter().zip(&p.b) {
            let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
            let mut r: Vec<f64> = row.iter().map(|v| v / norm).collect();
            r.push(-1.0);
            a.push(r);
            b.push(bi / norm);
        }
        let zero_h = vec![vec![0.0; n + 1]; n + 1];
        let mut g = vec![0.0; n + 1];
        g[n] = 1.0;
        let (xs, st) = oracle(&zero_h, &g, &a, &b);
        assert_eq!(st, SolverStatus::Solved, "case {case}: phase-1 LP {st:?}");
        let s_min = xs[n];
        assert!(s_min > 0.0);
        assert!(violation >= s_min - 1e-9 * (1.0 + s_min), "case {case}: violation {violation} below the least {s_min}");
        assert!(violation <= s_min + 1e-6 * (1.0 + s_min), "case {case}: violation {violation} vs least {s_min}");
        // And the point minimises the objective over the rows relaxed by that violation.
        let relaxed: Vec<f64> = p.a.iter().zip(&p.b).map(|(row, &bi)| bi + violation * row.iter().map(|v| v * v).sum::<f64>().sqrt()).collect();
        // Our point satisfies the KKT conditions of the relaxed program (its multipliers are
        // those of the second program) …
        let rp = Program { n: p.n, h: p.h.clone(), g: p.g.clone(), a: p.a.clone(), b: relaxed.clone() };
        check_kkt(&rp, &qp, 1e-7);
        // … and, where the interior-point method converges on that thin set, matches its optimum.
        let (xr, st) = oracle(&p.h, &p.g, &p.a, &relaxed);
        if st == SolverStatus::Solved {
            let (fo, fc) = (objective(&p, qp.x()), objective(&p, &xr));
            assert!((fo - fc).abs() <= 1e-6 * (1.0 + fc.abs()), "case {case}: relaxed objective {fo} vs {fc}");
            solved += 1;
        }
    }
    assert!(solved > 150, "the relaxed programs were solved by clarabel {solved} times only");
}

#[test]
fn warm_start_reaches_the_cold_optimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut warm = Qp::new(80);
    let mut cold = Qp::new(80);
    let (mut it_warm, mut it_cold) = (0, 0);
    for _ in 0..20 {
        let mut p = random_program(&mut rng, true);
        p.g.iter_mut().for_each(|v| *v *= 4.0);
        for _ in 0..30 {
            // A slowly drifting program, as in a control loop.
            for v in p.g.iter_mut() {
                *v += rng.random_range(-0.05..0.05);
            }
            for v in p.b.iter_mut() {
                *v += rng.random_range(0.0..0.01);
            }
            assert_eq!(ours(&p, &mut warm), QpStatus::Optimal);
            cold.cold();
            assert_eq!(ours(&p, &mut cold), QpStatus::Optimal);
            check_kkt(&p, &warm, 1e-9);
            for i in 0..p.n {
                assert!((warm.x()[i] - cold.x()[i]).abs() <= 1e-9 * (1.0 + cold.x()[i].abs()));
            }
            it_warm += warm.iterations();
            it_cold += cold.iterations();
        }
    }
    assert!(it_warm <= it_cold, "warm {it_warm} vs cold {it_cold} iterations");
}

#[test]
fn bad_sizes_are_refused() {
    let mut qp = Qp::new(2);
    assert!(qp.reset(0).is_err());
    assert!(qp.reset(8).is_err());
    qp.reset(2).unwrap();
    assert!(qp.push_row(&[1.0], 0.0).is_err());
    qp.push_row(&[1.0, 0.0], 1.0).unwrap();
    qp.push_row(&[0.0, 1.0], 1.0).unwrap();
    assert!(qp.push_row(&[1.0, 1.0], 1.0).is_err());
    // H = 0 is not strictly convex.
    assert_eq!(qp.solve(), QpStatus::NotConvex);
}
