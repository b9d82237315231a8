//! Golden-section search for the minimum of a unimodal function on an
//! interval: the pre-landing's inclination refinement (paper Eq. 7) and
//! the stance load's internal force share it.

/// Shrinks [a, b] by the golden ratio, keeping the lower of the two
/// interior evaluations' `cost`, while `b − a > tolerance` and at most
/// `max_iterations` times; returns the last two interior evaluations
/// (point, value). `f` is called once per new interior point, in order.
pub fn golden_section<T>(
    (mut a, mut b): (f64, f64),
    tolerance: f64,
    max_iterations: usize,
    mut f: impl FnMut(f64) -> T,
    cost: impl Fn(&T) -> f64,
) -> [(f64, T); 2] {
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - phi * (b - a);
    let mut x2 = a + phi * (b - a);
    let mut f1 = f(x1);
    let mut f2 = f(x2);
    let mut iterations = 0;
    while b - a > tolerance && iterations < max_iterations {
        iterations += 1;
        if cost(&f1) <= cost(&f2) {
            b = x2;
            (x2, f2) = (x1, f1);
            x1 = b - phi * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            (x1, f1) = (x2, f2);
            x2 = a + phi * (b - a);
            f2 = f(x2);
        }
    }
    [(x1, f1), (x2, f2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_finds_the_vertex_of_a_parabola_and_of_a_kink() {
        for (f, at) in [
            (
                Box::new(|x: f64| (x - 0.3).powi(2)) as Box<dyn Fn(f64) -> f64>,
                0.3,
            ),
            (Box::new(|x: f64| (x + 1.25).abs() + 2.0), -1.25),
        ] {
            let [(x1, f1), (x2, f2)] = golden_section((-4.0, 3.0), 1e-10, 200, &f, |v| *v);
            let x = if f1 <= f2 { x1 } else { x2 };
            assert!((x - at).abs() < 1e-9, "{x} vs {at}");
        }
    }
}
