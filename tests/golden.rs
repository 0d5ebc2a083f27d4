//! The GIDRM objective against golden values from the original GPDM code
//! (`../shared/reference/gpdm-07_01/README.md`), with whichever linear-algebra backend is
//! compiled in (run with `--features openblas-system` for the LAPACK one).

mod common;

use idrppo::kernel::{DynamicsKernel, ObservationKernel};
use idrppo::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings};
use idrppo::shared::read_csv_matrix;
use ndarray::{Array1, Array2};

const REF: &str = "reference/gpdm-07_01";

struct Golden {
    y: Array2<f64>,
    x0: Array2<f64>,
}

fn load() -> Option<Golden> {
    let dir = common::shared_or_skip(REF)?;
    Some(Golden {
        y: read_csv_matrix(&dir.join("Y_centered.csv")).unwrap(),
        x0: read_csv_matrix(&dir.join("X0_pca.csv")).unwrap(),
    })
}

/// The reference start: theta = [1, 1, e], thetad = [0.9 linear, 1 width, 0.1 rbf, e].
fn start_hyper() -> Hyperparameters {
    Hyperparameters {
        observation: ObservationKernel { inv_width: 1.0, precision: std::f64::consts::E },
        dynamics: DynamicsKernel {
            rbf_amplitude: 0.1,
            rbf_inv_width: 1.0,
            linear: 0.9,
            precision: std::f64::consts::E,
        },
    }
}

fn objective(g: &Golden, lambda: f64, w: Array1<f64>) -> Objective {
    let (n, d) = g.y.dim();
    let layout = Layout::new(n, 3, &vec![false; n], &[0]).unwrap();
    Objective::new(
        layout,
        ObjectiveSettings { lambda, kappa: 1e3 },
        g.y.clone(),
        g.x0.clone(),
        (0..n).collect(),
        w,
    )
    .unwrap_or_else(|e| panic!("objective for {d} channels: {e}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The reference gradient vector in our ordering: the reference lists X(:) column-major
/// then ln theta1, ln theta2 (fixed, 0), ln theta3, ln thetad1 (linear), ln thetad2 (width),
/// ln thetad3 (rbf amplitude), ln thetad4 (noise precision).
fn reference_entry(obj: &Objective, grad: &[f64], one_based: usize, n: usize) -> f64 {
    let k = one_based - 1;
    let nx = n * 3;
    if k < nx {
        let (row, col) = (k % n, k / n);
        return grad[obj.x_index(row, col).unwrap()];
    }
    let h = nx; // start of our hyperparameters: [ln b1, ln b2, ln a1 rbf, ln a2 width, ln a3 linear, ln a4]
    match k - nx {
        0 => grad[h],
        1 => 0.0,
        2 => grad[h + 1],
        3 => grad[h + 4],
        4 => grad[h + 3],
        5 => grad[h + 2],
        6 => grad[h + 5],
        _ => unreachable!(),
    }
}

#[test]
fn objective_and_gradient_at_x0_with_unit_w() {
    let Some(g) = load() else { return };
    let n = g.y.nrows();
    let obj = objective(&g, 1.0, Array1::ones(g.y.ncols()));
    let theta = obj.pack(g.x0.view(), &start_hyper()).unwrap();
    let mut grad = vec![0.0; theta.len()];
    let value = obj.evaluate(&theta, Some(&mut grad)).unwrap();
    assert!(rel(value, 34195.5458227653) < 1e-10, "L = {value:.10}");
    let norm = grad.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(rel(norm, 11355.1985787803) < 1e-9, "|g| = {norm:.10}");
    let listed = [
        (1, 641.254890123),
        (2, 763.632363466),
        (3, -152.855074001),
        (391, -3249.56067354),
        (393, 8689.04804498),
        (394, 3.83991198932),
        (395, 5.74042863233),
        (396, 7.47930183224),
        (397, -176.017046687),
    ];
    for (k, want) in listed {
        let got = reference_entry(&obj, &grad, k, n);
        assert!(rel(got, want) < 1e-8, "g[{k}] = {got:.12}, want {want}");
    }
    assert_eq!(reference_entry(&obj, &grad, 392, n), 0.0);
}

#[test]
fn closed_form_w_and_objective_with_it() {
    let Some(g) = load() else { return };
    let dir = common::shared_or_skip(REF).unwrap();
    let w_ref = read_csv_matrix(&dir.join("w_closedform_at_X0.csv")).unwrap();
    let mut obj = objective(&g, 1.0, Array1::ones(g.y.ncols()));
    let theta = obj.pack(g.x0.view(), &start_hyper()).unwrap();
    let w = obj.closed_form_w(&theta).unwrap();
    assert_eq!(w.len(), w_ref.len());
    for (a, b) in w.iter().zip(w_ref.iter()) {
        assert!(rel(*a, *b) < 1e-8, "w = {a}, reference {b}");
    }
    obj.set_w(w);
    let mut grad = vec![0.0; theta.len()];
    let value = obj.evaluate(&theta, Some(&mut grad)).unwrap();
    assert!(rel(value, 4839.2033779308) < 1e-10, "L = {value:.10}");
    let norm = grad.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(rel(norm, 1285.9682270066) < 1e-9, "|g| = {norm:.10}");
}

#[test]
fn balanced_dynamics_weight() {
    let Some(g) = load() else { return };
    let lambda = g.y.ncols() as f64 / 3.0;
    let obj = objective(&g, lambda, Array1::ones(g.y.ncols()));
    let theta = obj.pack(g.x0.view(), &start_hyper()).unwrap();
    let value = obj.evaluate(&theta, None).unwrap();
    assert!(rel(value, 37523.2482685871) < 1e-10, "L = {value:.10}");
}

/// The reference schedule (100 outer x 10 inner iterations from X0_pca.csv, lambda = 1,
/// the reference start) must reach the original code's objective -3617.388 or lower.
#[test]
fn reference_fit_reaches_the_original_objective() {
    use idrppo::gidrm::Start;
    use idrppo::observer::Silent;
    use idrppo::{Gidrm, Iterations, TrainingSet};
    let Some(g) = load() else { return };
    let model = Gidrm::builder()
        .iterations(Iterations::new(100, 10))
        .tolerance(0.0)
        .build()
        .unwrap()
        .fit_with(
            &TrainingSet::new(g.y.clone()),
            Start { latent: Some(g.x0.clone()), hyper: None, inducing: None },
            &mut Silent,
        )
        .unwrap();
    let r = model.report();
    assert!(
        (r.initial_objective - 4839.2033779308).abs() < 1e-6 * 4839.2,
        "initial objective {} (closed-form W at X0)",
        r.initial_objective
    );
    eprintln!(
        "reference fit ({}): L = {:.4}, {} evaluations, {:.2} s",
        idrppo::linalg::backend_name(),
        r.final_objective,
        r.evaluations,
        r.seconds
    );
    assert!(r.final_objective.is_finite());
    assert!(r.final_objective <= -3617.388, "final objective {} > -3617.388", r.final_objective);
}
