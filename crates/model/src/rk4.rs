//! One classical RK4 step of `dx/dt = f(x)` in place, its scratch held by the caller so
//! that a step does not allocate. The one RK4 of the point dynamics: the prediction map
//! ([`DiscreteMap`](crate::DiscreteMap)) and the analytic plant (`feasible-plant`) both
//! step with it, so the controller's model and the simulated robot integrate alike.

/// The scratch of an RK4 step for states of one dimension: the four slopes and the
/// stage point.
#[derive(Clone, Debug)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
}

impl Rk4 {
    /// Scratch for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            stage: vec![0.0; dim],
        }
    }

    /// The state dimension the scratch is for.
    pub fn dim(&self) -> usize {
        self.stage.len()
    }

    /// `x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4)`, each slope `k_i = f(stage_i)` written by
    /// `f(stage, slope)`. The first error of `f` ends the step with `x` unchanged. Only
    /// the leading `min(x.len(), dim)` entries take part (never an index out of range;
    /// callers pass `x` of the scratch's dimension).
    pub fn step<E>(
        &mut self,
        x: &mut [f64],
        h: f64,
        mut f: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    ) -> Result<(), E> {
        let m = x.len().min(self.dim());
        let x = &mut x[..m];
        let stage = &mut self.stage[..m];
        let [k1, k2, k3, k4] = &mut self.k;
        let (k1, k2, k3, k4) = (&mut k1[..m], &mut k2[..m], &mut k3[..m], &mut k4[..m]);
        f(x, k1)?;
        for ((s, xi), k) in stage.iter_mut().zip(x.iter()).zip(k1.iter()) {
            *s = xi + 0.5 * h * k;
        }
        f(stage, k2)?;
        for ((s, xi), k) in stage.iter_mut().zip(x.iter()).zip(k2.iter()) {
            *s = xi + 0.5 * h * k;
        }
        f(stage, k3)?;
        for ((s, xi), k) in stage.iter_mut().zip(x.iter()).zip(k3.iter()) {
            *s = xi + h * k;
        }
        f(stage, k4)?;
        for ((((xi, a), b), c), d) in x.iter_mut().zip(&*k1).zip(&*k2).zip(&*k3).zip(&*k4) {
            *xi += h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_step_of_exponential_decay_is_the_fourth_order_taylor_polynomial() {
        // dx/dt = -x: one RK4 step multiplies x by 1 - h + h^2/2 - h^3/6 + h^4/24.
        let mut rk4 = Rk4::new(1);
        let h = 0.1f64;
        let mut x = [2.0];
        rk4.step(&mut x, h, |x, dx| {
            dx[0] = -x[0];
            Ok::<(), ()>(())
        })
        .expect("no error");
        let factor = 1.0 - h + h * h / 2.0 - h.powi(3) / 6.0 + h.powi(4) / 24.0;
        assert!((x[0] - 2.0 * factor).abs() < 1e-15, "{}", x[0]);
    }

    #[test]
    fn an_error_of_the_slope_leaves_the_state_and_a_short_state_is_not_indexed_past() {
        let mut rk4 = Rk4::new(2);
        let mut x = [1.0, 2.0];
        let mut calls = 0;
        let r = rk4.step(&mut x, 0.1, |_, _| {
            calls += 1;
            if calls == 3 {
                Err("third slope")
            } else {
                Ok(())
            }
        });
        assert_eq!((r, x), (Err("third slope"), [1.0, 2.0]));
        let mut short = [1.0];
        rk4.step(&mut short, 0.1, |_, dx| {
            dx.fill(1.0);
            Ok::<(), ()>(())
        })
        .expect("no error");
        assert!((short[0] - 1.1).abs() < 1e-15);
    }
}
