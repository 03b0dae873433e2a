//! Every term of the objective, value and gradient, on one thread, on the standard scene (the
//! reference's conformance scene in `tests/data/refscene`: 49 frames, a 5,000-point object, a
//! 10,475-vertex person, 2,000 observed points and pixels per frame). Each term is timed in two
//! configurations in the same run: the exact, reference-compatible objective (the baseline)
//! and hoipage's default (distance grids, pixel budgets), so a regression shows as a ratio.
//! The whole objective is timed the same way, and the contact edges' resolution that every
//! evaluation does once (the body side of each edge) on its own.
//!
//! Run: `cargo bench -p optim --bench terms`

use criterion::{Criterion, criterion_group, criterion_main};
use optim::settings::ContactSide;
use optim::{IndexSettings, Objective, ObjectiveSettings, PoseGradient};
use std::hint::black_box;
use std::path::Path;

fn terms(c: &mut Criterion) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/refscene");
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    // The scene was made with the reference's closer-side rule (tests/data/refscene/README.md).
    let default = ObjectiveSettings {
        contact_side: ContactSide::Closer,
        ..ObjectiveSettings::default()
    };
    for (label, index, settings) in [
        (
            "exact_reference",
            IndexSettings::exact(),
            ObjectiveSettings::reference(),
        ),
        ("default", IndexSettings::default(), default),
    ] {
        let (problem, poses) = optim::refscene::load(&scene, index).expect("the standard scene");
        let objective = Objective::standard(settings);
        let mut g = c.benchmark_group(format!("term_{label}"));
        // An evaluation resolves the contact edges once and its terms share them: timed alone,
        // and given to every term.
        g.bench_function("contact_groups", |b| {
            b.iter(|| one_thread.install(|| black_box(objective.contact_groups(&problem, &poses))))
        });
        let groups = objective.contact_groups(&problem, &poses);
        for (term, _) in &objective.terms {
            let name = term.name();
            g.bench_function(name, |b| {
                b.iter(|| {
                    one_thread.install(|| {
                        black_box(objective.evaluate_term_sharing(
                            name,
                            &problem,
                            &poses,
                            Some(groups.clone()),
                        ))
                    })
                })
            });
        }
        let mut grad = PoseGradient::zeros_like(&poses);
        g.bench_function("whole_objective", |b| {
            b.iter(|| {
                one_thread.install(|| {
                    black_box(
                        objective
                            .evaluate(&problem, &poses, 300, 600, &mut grad)
                            .total,
                    )
                })
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .measurement_time(std::time::Duration::from_secs(2))
        .warm_up_time(std::time::Duration::from_millis(500));
    targets = terms
}
criterion_main!(benches);
