//! The bias priors of the IMU initialisation (step 9, `imu_priors.rs`): the ridge against an
//! independent stacked least squares, the refinement's optimum of the total cost by finite
//! differences, the limits of a weak and a tight prior, and a yaw-only motion made well-posed.

use super::*;
use nalgebra::DMatrix;

fn with_priors(accel_sigma_m_s2: f64, gyro_sigma_rad_s: f64) -> ImuInitOptions {
    ImuInitOptions { accel_bias_prior_sigma_m_s2: accel_sigma_m_s2, gyro_bias_prior_sigma_rad_s: gyro_sigma_rad_s, ..Default::default() }
        .unbounded()
}

fn noisy_problem(seed: u64) -> (UniformPoseSpline, Vec<ImuSample>, VisualFrame) {
    let mut rng = Lcg(seed);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let frame = VisualFrame::new();
    (frame.apply(&metric), samples, frame)
}

#[test]
fn the_linear_ridge_is_the_least_squares_solution_with_prior_rows_stacked() {
    let (visual, samples, _) = noisy_problem(51);
    let terms: Vec<_> = samples.iter().map(|s| super::super::sample_terms(&visual, s, &extrinsics()).unwrap()).collect();
    let ridge = 250.0;
    let solved = super::super::solve_linear(&terms, ridge).unwrap();
    // Independent reference: the 3N + 3 rows [a, −I, R_wi] and √ridge·[0, 0, I], solved by SVD.
    let rows = 3 * terms.len() + 3;
    let mut a = DMatrix::<f64>::zeros(rows, super::super::linear::LINEAR_UNKNOWNS);
    let mut y = nalgebra::DVector::<f64>::zeros(rows);
    for (k, t) in terms.iter().enumerate() {
        for i in 0..3 {
            a[(3 * k + i, 0)] = t.acceleration[i];
            a[(3 * k + i, 1 + i)] = -1.0;
            for j in 0..3 {
                a[(3 * k + i, 4 + j)] = t.world_from_imu[(i, j)];
            }
            y[3 * k + i] = t.rotated_specific_force_m_s2[i];
        }
    }
    for i in 0..3 {
        a[(3 * terms.len() + i, 4 + i)] = ridge.sqrt();
    }
    let reference = a.svd(true, true).solve(&y, 1e-12).unwrap();
    let solved_x = [
        solved.scale,
        solved.gravity_m_s2.x,
        solved.gravity_m_s2.y,
        solved.gravity_m_s2.z,
        solved.accel_bias_m_s2.x,
        solved.accel_bias_m_s2.y,
        solved.accel_bias_m_s2.z,
    ];
    let free = super::super::solve_linear(&terms, 0.0).unwrap();
    eprintln!("ridge {ridge}: b_a {:?} (free {:?}), reference {:?}", solved.accel_bias_m_s2, free.accel_bias_m_s2, reference);
    for (x, r) in solved_x.iter().zip(reference.iter()) {
        assert!((x - r).abs() < 1e-9 * (1.0 + r.abs()), "{x} against {r}");
    }
    // The ridge shrinks the bias (a test of the reference too: it must differ from the free fit).
    assert!(solved.accel_bias_m_s2.norm() < free.accel_bias_m_s2.norm() - 1e-3);
}

/// The refinement's total cost: Σ|r/σ_a|² over samples plus |b_a|²/σ_p².
fn total_cost(visual: &UniformPoseSpline, samples: &[ImuSample], biases: &ImuBiases, state: &ImuState, sigma_p: f64) -> f64 {
    let normal = super::super::refinement_normal(visual, samples, biases, state, &extrinsics(), &noise()).unwrap();
    normal.accel_sum_squares_m2_s4 / noise().accel_sigma_m_s2.powi(2) + biases.accel_m_s2.norm_squared() / (sigma_p * sigma_p)
}

#[test]
fn the_refined_solution_minimises_the_cost_with_the_prior_by_finite_differences() {
    let (visual, samples, _) = noisy_problem(52);
    let sigma_p = 0.02;
    let init = initialise(&visual, &samples, &extrinsics(), &noise(), &with_priors(sigma_p, f64::INFINITY)).unwrap();
    let (state, biases) = (init.state(), init.biases);
    let base = total_cost(&visual, &samples, &biases, &state, sigma_p);
    // The six unknowns: scale, the two gravity axes, the three bias axes, each with its step.
    let perturbed = |unknown: usize, d: f64| {
        let (mut s, mut b) = (state, biases);
        match unknown {
            0 => s.scale += d,
            1 => s.gravity = s.gravity.perturbed(&[d, 0.0]),
            2 => s.gravity = s.gravity.perturbed(&[0.0, d]),
            axis => b.accel_m_s2[axis - 3] += d,
        }
        total_cost(&visual, &samples, &b, &s, sigma_p)
    };
    for unknown in 0..6 {
        let h = [1e-4 * init.scale, 1e-5, 1e-5, 1e-4, 1e-4, 1e-4][unknown];
        let (below, above) = (perturbed(unknown, -h), perturbed(unknown, h));
        // At a minimum the central difference vanishes (relative to the curvature's step).
        let slope = (above - below) / (2.0 * h);
        let curvature = (above - 2.0 * base + below) / (h * h);
        eprintln!("unknown {unknown}: slope {slope:.3e}, curvature·h {:.3e}", curvature * h);
        assert!(curvature > 0.0 && slope.abs() < 1e-3 * curvature * h.max(1e-3), "unknown {unknown}: slope {slope}, curvature {curvature}");
    }
    // Without the prior term in the cost the same point is not a minimum along the bias.
    let grad_data = {
        let mut b = biases;
        b.accel_m_s2.x += 1e-4;
        (total_cost(&visual, &samples, &b, &state, f64::INFINITY) - total_cost(&visual, &samples, &biases, &state, f64::INFINITY)) / 1e-4
    };
    assert!(grad_data.abs() > 10.0 * 1e-4, "the prior should pull the bias off the data's optimum: {grad_data}");
}

#[test]
fn a_weak_prior_changes_nothing_and_a_tight_one_pins_both_biases_at_zero() {
    let (visual, samples, frame) = noisy_problem(53);
    let free = initialise(&visual, &samples, &extrinsics(), &noise(), &with_priors(f64::INFINITY, f64::INFINITY)).unwrap();
    let weak = initialise(&visual, &samples, &extrinsics(), &noise(), &with_priors(1e3, 1e3)).unwrap();
    let tight = initialise(&visual, &samples, &extrinsics(), &noise(), &with_priors(1e-6, 1e-8)).unwrap();
    eprintln!("free {:?}\nweak {:?}\ntight {:?}", free.biases, weak.biases, tight.biases);
    assert!((weak.scale / free.scale - 1.0).abs() < 1e-9);
    assert!(
        (weak.biases.accel_m_s2 - free.biases.accel_m_s2).amax() < 1e-9 && (weak.biases.gyro_rad_s - free.biases.gyro_rad_s).amax() < 1e-12
    );
    assert!(tight.biases.accel_m_s2.amax() < 1e-6 && tight.biases.gyro_rad_s.amax() < 1e-6);
    // Pinned at zero, the true bias (0.14 m/s²) goes into the tilt: gravity errs by about
    // asin(|b_a,⊥|/9.81) ≈ 0.8°, where the free solution is within its noise.
    let tilt = |init: &ImuInitialisation| init.gravity.direction().angle(&frame.gravity_direction()).to_degrees();
    eprintln!("gravity error: free {:.3}°, tight {:.3}°", tilt(&free), tilt(&tight));
    assert!(tilt(&free) < 0.1 && tilt(&tight) > 0.3 && tilt(&tight) < 1.0);
    // The reported σ include the prior.
    assert!(tight.conditioning.accel_bias_sigma_m_s2 < 1.01e-6 && tight.conditioning.gyro_bias_sigma_rad_s < 1.01e-8);
}

#[test]
fn a_prior_makes_a_yaw_only_motion_well_posed() {
    // Rotation about the world's vertical only, positions well excited: without a prior the
    // bias along the axis cannot be told from gravity (the linear stage is rank 6).
    let mut rng = Lcg(54);
    let mut metric = metric_spline(&mut rng, 40, 0.0, |rng, _| rng.vector() * 0.3);
    for (k, c) in metric.control_points_mut().iter_mut().enumerate() {
        c.rotation = so3::exp(&Vector3::new(0.0, 0.0, 0.2 * k as f64));
    }
    let biases = ImuBiases { accel_m_s2: Vector3::zeros(), ..true_biases() };
    let samples = imu_samples(&metric, &biases, None);
    let frame = VisualFrame::new();
    let visual = frame.apply(&metric);
    let free = linear_solution(&visual, &samples, &extrinsics()).unwrap();
    let init = initialise(&visual, &samples, &extrinsics(), &noise(), &with_priors(0.01, f64::INFINITY)).unwrap();
    let gravity_error = init.gravity.direction().angle(&frame.gravity_direction());
    eprintln!(
        "yaw only: free linear condition {:.2e}; with prior condition {:.2e}, scale error {:.2e}, gravity {gravity_error:.2e} rad, b_a {:?}",
        free.condition_number,
        init.conditioning.condition_number,
        (init.scale * VISUAL_PER_METRE - 1.0).abs(),
        init.biases.accel_m_s2
    );
    assert!(!(free.condition_number < 1e6));
    assert!(init.conditioning.condition_number < 1e4);
    assert!((init.scale * VISUAL_PER_METRE - 1.0).abs() < 1e-6 && gravity_error < 1e-6 && init.biases.accel_m_s2.amax() < 1e-6);
}
