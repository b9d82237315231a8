//! Scaling of the generated code with the number of links (counted, not
//! timed), and the 2-link chain's mass matrix against a hand formula.
//!
//! The TMT products M̄ = T̄ᵀ M T̄ and d_EOM = T̄ᵀ (f − M g) over a chain of n
//! links are O(n³) after sharing (n² entries of sums over O(n) bodies); a
//! lost cache or lost sharing shows up as a faster growth.

use std::sync::LazyLock;

use catland_codegen::emit::{self, Config};
use catland_codegen::{Interpreter, Tmt, chain};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

const SIZES: [usize; 5] = [2, 5, 10, 20, 30];

struct Built {
    links: usize,
    tmt: Tmt,
}

static BUILT: LazyLock<Vec<Built>> = LazyLock::new(|| {
    SIZES
        .iter()
        .map(|&links| Built {
            links,
            tmt: Tmt::build(&chain::chain(links)),
        })
        .collect()
});

fn ops(tmt: &Tmt, name: &str) -> usize {
    let f = tmt
        .function(name)
        .unwrap_or_else(|| panic!("no function {name}"));
    tmt.operation_count(f).total()
}

fn counts(name: &str) -> Vec<(usize, usize)> {
    BUILT.iter().map(|b| (b.links, ops(&b.tmt, name))).collect()
}

/// Growth no faster than C n³: from 10 to 30 links at most 27 × 1.5, from
/// 10 to 20 at most 8 × 1.5, and monotone.
fn check_cubic(name: &str) {
    let c = counts(name);
    eprintln!("{name}: {c:?}");
    for w in c.windows(2) {
        assert!(w[1].1 > w[0].1, "{name}: not growing: {c:?}");
    }
    let at = |n: usize| c.iter().find(|(l, _)| *l == n).unwrap().1 as f64;
    let r30 = at(30) / at(10);
    let r20 = at(20) / at(10);
    assert!(
        r30 <= 27.0 * 1.5,
        "{name}: ops(30)/ops(10) = {r30:.1} > 40.5: {c:?}"
    );
    assert!(
        r20 <= 8.0 * 1.5,
        "{name}: ops(20)/ops(10) = {r20:.1} > 12: {c:?}"
    );
    // And the cubic constant does not grow: ops(n)/n³ at 30 links is at
    // most 1.5 times that at 10.
    let per = |n: usize| at(n) / (n as f64).powi(3);
    assert!(per(30) <= 1.5 * per(10), "{name}: {c:?}");
}

#[test]
fn mass_matrix_operations_grow_at_most_cubically() {
    check_cubic("mass_matrix");
}

#[test]
fn d_eom_operations_grow_at_most_cubically() {
    check_cubic("d_eom");
}

#[test]
fn dimensions_follow_the_link_count() {
    for b in BUILT.iter() {
        assert_eq!(b.tmt.dof, b.links + 2, "floating base: 3 + (n − 1)");
        assert_eq!(b.tmt.bodies, b.links);
        // One point (`tip`: 4 functions) plus the COM (3): 11 + 4 + 3.
        assert_eq!(b.tmt.functions.len(), 18);
    }
}

#[test]
fn emitted_code_for_30_links_is_bounded() {
    let b = BUILT.iter().find(|b| b.links == 30).unwrap();
    let model = chain::chain(30);
    let text = emit::model_file(&model, &b.tmt, &Config::default());
    eprintln!("chain30: {} bytes", text.len());
    // M̄ and d_EOM appear twice (alone and in `mass_matrix_and_d_eom`):
    // about 4.9 MB at 30 links; a bound, not an exact figure.
    assert!(text.len() < 6_000_000, "{} bytes", text.len());
    // Still one fn per function, and `trig` with the `_with` twins of M̄
    // with d_EOM and of the tip's position and kinematics.
    assert_eq!(text.matches("\npub fn ").count(), b.tmt.functions.len() + 4);
}

// ---------------------------------------------------------------------------
// The 2-link chain by hand

static CHAIN2: LazyLock<Interpreter> = LazyLock::new(|| Interpreter::new(chain::chain(2)));

/// Two uniform rods (L = 0.1 m, m = 0.1 kg, I = m L² / 12), each with its
/// COM at (0, −L/2) in its frame, the second hanging from the first's end;
/// q = [x, y, θ, q1], φ1 = θ + q1:
///
/// c0 = (x + L/2 sin θ, y − L/2 cos θ),
/// c1 = (x + L sin θ + L/2 sin φ1, y − L cos θ − L/2 cos φ1).
fn hand_mass_matrix(q: &[f64]) -> [[f64; 4]; 4] {
    let (l, m) = (0.1, 0.1);
    let i = m * l * l / 12.0;
    let (th, q1) = (q[2], q[3]);
    let phi = th + q1;
    let (mx_t, my_t) = (
        m * (l / 2.0 * th.cos()) + m * (l * th.cos() + l / 2.0 * phi.cos()),
        m * (l / 2.0 * th.sin()) + m * (l * th.sin() + l / 2.0 * phi.sin()),
    );
    let (mx_1, my_1) = (m * l / 2.0 * phi.cos(), m * l / 2.0 * phi.sin());
    let m_tt = m * l * l / 4.0 + i + m * (l * l + l * l / 4.0 + l * l * q1.cos()) + i;
    let m_t1 = m * (l * l / 2.0 * q1.cos() + l * l / 4.0) + i;
    let m_11 = m * l * l / 4.0 + i;
    [
        [2.0 * m, 0.0, mx_t, mx_1],
        [0.0, 2.0 * m, my_t, my_1],
        [mx_t, my_t, m_tt, m_t1],
        [mx_1, my_1, m_t1, m_11],
    ]
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 32,
        rng_seed: RngSeed::Fixed(2),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn chain2_mass_matrix_by_hand(q in prop::collection::vec(-3.0..3.0f64, 4)) {
        let got = CHAIN2.evaluate_named("mass_matrix", &q, &[]);
        let want = hand_mass_matrix(&q);
        for r in 0..4 {
            for c in 0..4 {
                // Entries are ≤ 0.2; the formula and the DAG differ only in
                // rounding (a few ulps).
                prop_assert!(
                    (got[r * 4 + c] - want[r][c]).abs() <= 1e-15,
                    "M[{}][{}] = {:e}, by hand {:e}",
                    r, c, got[r * 4 + c], want[r][c]
                );
            }
        }
    }
}
