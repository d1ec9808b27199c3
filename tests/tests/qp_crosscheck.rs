//! Our ADMM solver against Clarabel (tight tolerances) on closed-loop catching sequences and
//! seeded random box-QPs of the same structure: same solution within 1e-3 (∞-norm) and the same
//! objective within 1e-4 relative.

use clarabel::solver::SolverStatus;
use rand::{SeedableRng, rngs::StdRng};
use softcatch_benches::clarabel_ref::{Accuracy, solve_axis};
use softcatch_core::qp::{AxisConfig, AxisData, Status, objective};
use softcatch_tests::qp_cases;

fn compare(label: &str, config: &AxisConfig, data: &AxisData<'_>, ours: &[f64]) -> f64 {
    let r = solve_axis(config, data, Accuracy::Tight);
    assert_eq!(
        r.status,
        SolverStatus::Solved,
        "{label}: Clarabel {:?}",
        r.status
    );
    let dv = ours
        .iter()
        .zip(&r.velocities)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dv <= 1e-3, "{label}: max |Δv| = {dv:.3e} against Clarabel");
    let (fo, fr) = (
        objective(config, data, ours),
        objective(config, data, &r.velocities),
    );
    assert!(
        (fo - fr).abs() <= 1e-4 * fr.abs().max(1.0),
        "{label}: objective {fo} vs Clarabel {fr}"
    );
    dv
}

#[test]
fn closed_loop_sequences_match_clarabel() {
    let mut rng = StdRng::seed_from_u64(0x51ab_0001);
    // 8 catches (4 with the noisy estimate), every 12th tick, x y z: ~600 instances. The
    // solutions are the warm-started receding-horizon ones the planner actually produced.
    let cases = qp_cases::closed_loop(&mut rng, 8, 12);
    assert!(cases.len() >= 500, "only {} instances", cases.len());
    let mut worst: f64 = 0.0;
    for (label, rec) in &cases {
        worst = worst.max(compare(label, &rec.config, &rec.data(), &rec.solution));
    }
    println!(
        "{} closed-loop instances, worst max |Δv| = {worst:.2e}",
        cases.len()
    );
}

#[test]
fn random_box_qps_match_clarabel_or_say_they_did_not_converge() {
    // Random weights, Δt, horizon, limits and constant-acceleration references, cold starts.
    // A solve that converges must match Clarabel; one that does not must say so and return
    // a plan that respects the rate and velocity bounds (the projection contract).
    let mut rng = StdRng::seed_from_u64(0x51ab_0002);
    let mut worst: f64 = 0.0;
    let (mut solved, mut flagged) = (0, 0);
    for case in 0..500 {
        let case_qp = qp_cases::random_box_qp(&mut rng);
        let (config, data) = (case_qp.config, case_qp.data());
        let mut s = qp_cases::patient_solver(config);
        let info = *s.solve(&data);
        let label = format!("random case {case}");
        match info.status {
            Status::Solved => {
                solved += 1;
                worst = worst.max(compare(&label, &config, &data, s.solution()));
            }
            Status::MaxIterations => {
                flagged += 1;
                let (lo, hi) = config.bounds();
                let mut prev = data.velocity;
                for &v in s.solution() {
                    assert!(
                        v >= lo[1] - 1e-12 && v <= hi[1] + 1e-12,
                        "{label}: |v| bound"
                    );
                    assert!(
                        v - prev >= lo[0] - 1e-12 && v - prev <= hi[0] + 1e-12,
                        "{label}: rate"
                    );
                    prev = v;
                }
            }
            other => panic!("{label}: unexpected status {other:?} on a feasible instance"),
        }
    }
    println!(
        "{solved} of 500 random instances converged (worst max |Δv| = {worst:.2e}); \
         {flagged} reported MaxIterations with a bound-respecting plan"
    );
    assert!(solved >= 250, "only {solved} of 500 converged");
}
