//! Preconditioned conjugate gradients for the symmetric positive definite
//! systems `(M + s I) y = x` of the unit field iteration.

/// The work vectors of [`pcg`], kept between solves of one size: the
/// unit field iteration solves once per iteration, and fresh vectors of
/// 200K entries cost the kernel's zeroed pages every time.
#[derive(Debug, Default)]
pub struct PcgScratch {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

/// Solves `A x = b` from the initial guess in `x` until
/// `|b - A x| <= tolerance |b|` or `max_iterations`, with its work vectors
/// in `scratch`; returns the iterations and the final relative residual.
pub fn pcg(
    scratch: &mut PcgScratch,
    apply: &dyn Fn(&[f64], &mut [f64]),
    precondition: &mut dyn FnMut(&[f64], &mut [f64]),
    b: &[f64],
    x: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
) -> (usize, f64) {
    let n = b.len();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, c)| a * c).sum::<f64>();
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return (0, 0.0);
    }
    let PcgScratch { r, z, p, q } = scratch;
    // Every entry is written before it is read: r and q by `apply`, z by
    // `precondition`, p from z.
    for v in [&mut *r, &mut *z, &mut *p, &mut *q] {
        v.resize(n, 0.0);
    }
    apply(x, r);
    for i in 0..n {
        r[i] = b[i] - r[i];
    }
    let mut rz = 0.0;
    let mut residual = dot(r, r).sqrt() / b_norm;
    let mut iterations = 0;
    while residual > tolerance && iterations < max_iterations {
        precondition(r, z);
        let rz_new = dot(r, z);
        if iterations == 0 {
            p.copy_from_slice(z);
        } else {
            let beta = rz_new / rz;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        rz = rz_new;
        apply(p, q);
        let pq = dot(p, q);
        if !(pq > 0.0) {
            // Not positive definite along p (rounding at convergence): stop.
            break;
        }
        let alpha = rz / pq;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        iterations += 1;
        residual = dot(r, r).sqrt() / b_norm;
    }
    (iterations, residual)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_path_laplacian_with_a_jacobi_preconditioner() {
        let n = 50;
        let apply = |x: &[f64], y: &mut [f64]| {
            for i in 0..n {
                let mut v = 2.01 * x[i];
                if i > 0 {
                    v -= x[i - 1];
                }
                if i + 1 < n {
                    v -= x[i + 1];
                }
                y[i] = v;
            }
        };
        let truth: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n];
        apply(&truth, &mut b);
        let mut x = vec![0.0; n];
        let (it, res) = pcg(
            &mut PcgScratch::default(),
            &apply,
            &mut |r: &[f64], z: &mut [f64]| {
                for i in 0..n {
                    z[i] = r[i] / 2.01;
                }
            },
            &b,
            &mut x,
            1e-12,
            200,
        );
        assert!(res <= 1e-12 && it <= 60, "{it} iterations, residual {res}");
        for i in 0..n {
            assert!((x[i] - truth[i]).abs() < 1e-9);
        }
    }
}
