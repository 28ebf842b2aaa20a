//! Forward and forward+backward throughput of both models and both presets at batch
//! sizes 1, 8, 64 and 160, each next to the bound implied by its FLOP count and a faer
//! GEMM of comparable shape measured in the same run.
//!
//! The TC-GCN-self rows `adjacency` compare its products with Â dense and sparse
//! (`learning::model::AdjacencyProducts`) at batches 16, 32 and 640 in the same run.
//!
//! Run: `cargo bench -p learning --bench model` (all; ~2-3 minutes), or with a filter,
//! e.g. `cargo bench -p learning --bench model -- compact`. Each case runs single-threaded
//! (`Par::Seq`), like an actor's inference or a one-core learner. The table printed at
//! the end has, per case: measured samples/s, the bound `GEMM rate / FLOPs per sample`
//! (per-call FLOPs amortised over the batch), and their ratio. The `fwd+bwd 2 threads`
//! rows (batches 64 and 160) run the model with `set_threads(2)`; their bound is twice
//! the one-core bound.
//!
//! Reference GEMM per (preset, batch): the model's heaviest product — `[B*N, G] x [G, G]`
//! for the GCN (layer 2), `[B, V] x [V, E]` for A3C (the visual layer) — timed the
//! same way and converted to FLOP/s.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use learning::model::AdjacencyProducts;
use learning::{
    Model, ModelConstants, ModelDims, ModelInputs, ModelKind, ModelOutputs, ModelSizes, Workspace,
    flops_per_call, flops_per_frame,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The project's observation layout: 4 frames x 16 rays x 17 features, 29 detector
/// classes, 50-d GloVe, 53 categories, 5 actions (with Stop).
const DIMS: ModelDims = ModelDims {
    visual_len: 4 * 16 * 17,
    scores_len: 29,
    word_dim: 50,
    num_nodes: 53,
    num_actions: 5,
};
const BATCHES: [usize; 4] = [1, 8, 64, 160];

/// (total iterations, total time) per benchmark id, from criterion's own timing loops.
static RECORDS: Mutex<BTreeMap<String, (u64, Duration)>> = Mutex::new(BTreeMap::new());

fn record(id: &str, iters: u64, elapsed: Duration) {
    let mut records = RECORDS.lock().unwrap();
    let entry = records.entry(id.to_owned()).or_insert((0, Duration::ZERO));
    entry.0 += iters;
    entry.1 += elapsed;
}

fn seconds_per_iter(id: &str) -> Option<f64> {
    RECORDS
        .lock()
        .unwrap()
        .get(id)
        .map(|(iters, time)| time.as_secs_f64() / *iters as f64)
}

fn constants(rng: &mut ChaCha8Rng) -> ModelConstants<f32> {
    let nodes = DIMS.num_nodes;
    let mut adj = vec![0.0f32; nodes * nodes];
    for a in 0..nodes {
        adj[a * nodes + a] = 1.0;
        for b in 0..a {
            if rng.random_bool(0.1) {
                adj[a * nodes + b] = 1.0;
                adj[b * nodes + a] = 1.0;
            }
        }
    }
    kipf_normalise(&mut adj, nodes);
    ModelConstants {
        node_words: (0..nodes * DIMS.word_dim)
            .map(|_| rng.random::<f32>() - 0.5)
            .collect(),
        adj_norm: adj,
        // Every other category has a detector, as about half do in the project.
        node_detectors: (0..nodes)
            .map(|n| (n % 2 == 0).then_some((n / 2) % DIMS.scores_len))
            .collect(),
    }
}

/// `D^-1/2 A D^-1/2` in place, for an `A` with its self-loops already set.
fn kipf_normalise(adj: &mut [f32], nodes: usize) {
    let degree: Vec<f32> = adj.chunks(nodes).map(|row| row.iter().sum()).collect();
    for a in 0..nodes {
        for b in 0..nodes {
            adj[a * nodes + b] /= (degree[a] * degree[b]).sqrt();
        }
    }
}

/// What one forward + backward case needs besides the model: the inputs, the output
/// and gradient buffers, the output gradients, and the workspace.
struct TrainingStep<'a> {
    params: &'a [f32],
    inputs: ModelInputs<'a, f32>,
    logits: &'a mut [f32],
    values: &'a mut [f32],
    d_logits: &'a [f32],
    d_values: &'a [f32],
    grads: &'a mut [f32],
    workspace: &'a mut Workspace<f32>,
}

/// Times `iters` forward + backward passes of `model` and records them under `id`.
fn time_forward_backward(
    model: &Model<f32>,
    step: &mut TrainingStep<'_>,
    id: &str,
    iters: u64,
) -> Duration {
    let start = Instant::now();
    for _ in 0..iters {
        let outputs = ModelOutputs {
            logits: step.logits,
            values: step.values,
        };
        model
            .forward(step.params, step.workspace, step.inputs, outputs)
            .unwrap();
        model
            .backward(
                step.params,
                step.workspace,
                step.inputs,
                (step.d_logits, step.d_values),
                step.grads,
            )
            .unwrap();
        black_box(&step.grads);
    }
    let elapsed = start.elapsed();
    record(id, iters, elapsed);
    elapsed
}

fn preset_name(sizes: &ModelSizes) -> &'static str {
    if *sizes == ModelSizes::PAPER {
        "paper"
    } else {
        "compact"
    }
}

fn model_id(kind: ModelKind, sizes: &ModelSizes, mode: &str, batch: usize) -> String {
    format!("{}-{}/{mode}/{batch}", kind.slug(), preset_name(sizes))
}

fn bench_models(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for sizes in [ModelSizes::COMPACT, ModelSizes::PAPER] {
        for kind in [ModelKind::A3c, ModelKind::Gcn, ModelKind::TcGcn] {
            let model = Model::new(kind, DIMS, sizes, constants(&mut rng)).unwrap();
            let params = model.initial_params(1);
            let mut group = c.benchmark_group(format!("{}-{}", kind.slug(), preset_name(&sizes)));
            for batch in BATCHES {
                let visual: Vec<f32> = (0..batch * DIMS.visual_len).map(|_| rng.random()).collect();
                let scores: Vec<f32> = (0..batch * DIMS.detections_len())
                    .map(|_| rng.random())
                    .collect();
                let targets: Vec<u32> = (0..batch).map(|i| (i % DIMS.num_nodes) as u32).collect();
                let inputs = ModelInputs {
                    batch,
                    visual: &visual,
                    scores: &scores,
                    targets: &targets,
                };
                let mut logits = vec![0.0; batch * DIMS.num_actions];
                let mut values = vec![0.0; batch];
                let d_logits: Vec<f32> = (0..logits.len())
                    .map(|_| rng.random::<f32>() - 0.5)
                    .collect();
                let d_values: Vec<f32> = (0..batch).map(|_| rng.random::<f32>() - 0.5).collect();
                let mut grads = vec![0.0; params.len()];
                let mut workspace = Workspace::new();
                group.throughput(Throughput::Elements(batch as u64));
                let id = model_id(kind, &sizes, "forward", batch);
                group.bench_function(BenchmarkId::new("forward", batch), |b| {
                    b.iter_custom(|iters| {
                        let start = Instant::now();
                        for _ in 0..iters {
                            let outputs = ModelOutputs {
                                logits: &mut logits,
                                values: &mut values,
                            };
                            model
                                .forward(&params, &mut workspace, inputs, outputs)
                                .unwrap();
                            black_box(&logits);
                        }
                        let elapsed = start.elapsed();
                        record(&id, iters, elapsed);
                        elapsed
                    })
                });
                let id = model_id(kind, &sizes, "forward+backward", batch);
                group.bench_function(BenchmarkId::new("forward+backward", batch), |b| {
                    b.iter_custom(|iters| {
                        let mut step = TrainingStep {
                            params: &params,
                            inputs,
                            logits: &mut logits,
                            values: &mut values,
                            d_logits: &d_logits,
                            d_values: &d_values,
                            grads: &mut grads,
                            workspace: &mut workspace,
                        };
                        time_forward_backward(&model, &mut step, &id, iters)
                    })
                });
            }
            // Two rayon threads, large batches only (where PARALLEL_MIN_MACS lets it act).
            let mut parallel = model.clone();
            parallel.set_threads(2);
            for batch in [64, 160] {
                let visual: Vec<f32> = (0..batch * DIMS.visual_len).map(|_| rng.random()).collect();
                let scores: Vec<f32> = (0..batch * DIMS.detections_len())
                    .map(|_| rng.random())
                    .collect();
                let targets: Vec<u32> = (0..batch).map(|i| (i % DIMS.num_nodes) as u32).collect();
                let inputs = ModelInputs {
                    batch,
                    visual: &visual,
                    scores: &scores,
                    targets: &targets,
                };
                let (mut logits, mut values) =
                    (vec![0.0; batch * DIMS.num_actions], vec![0.0; batch]);
                let (d_logits, d_values) = (vec![0.01; logits.len()], vec![0.01; batch]);
                let mut grads = vec![0.0; params.len()];
                let mut workspace = Workspace::new();
                let id = model_id(kind, &sizes, "fwd+bwd 2 threads", batch);
                group.throughput(Throughput::Elements(batch as u64));
                group.bench_function(BenchmarkId::new("forward+backward-2-threads", batch), |b| {
                    b.iter_custom(|iters| {
                        let mut step = TrainingStep {
                            params: &params,
                            inputs,
                            logits: &mut logits,
                            values: &mut values,
                            d_logits: &d_logits,
                            d_values: &d_values,
                            grads: &mut grads,
                            workspace: &mut workspace,
                        };
                        time_forward_backward(&parallel, &mut step, &id, iters)
                    })
                });
            }
            group.finish();
        }
    }
}

/// Batches of the adjacency comparison: an actor's inference (16), the serial trainer's
/// (32), and an update's T x E rows (20 x 32).
const ADJACENCY_BATCHES: [usize; 3] = [16, 32, 640];

fn adjacency_id(products: AdjacencyProducts, batch: usize) -> String {
    format!("tc-gcn-self-compact/{products:?} adjacency fwd+bwd/{batch}")
}

/// TC-GCN-self (compact) forward + backward with its products with Â dense and sparse,
/// side by side in one run, on a graph of the mined graph's density (71 edges of 1378
/// pairs; [`constants`]' 10% would be denser than any mined graph).
fn bench_adjacency_products(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut constants = constants(&mut rng);
    let nodes = DIMS.num_nodes;
    let mut adj = vec![0.0f32; nodes * nodes];
    let mut edges = 0;
    for a in 0..nodes {
        adj[a * nodes + a] = 1.0;
    }
    while edges < 71 {
        let (a, b) = (rng.random_range(0..nodes), rng.random_range(0..nodes));
        if a != b && adj[a * nodes + b] == 0.0 {
            adj[a * nodes + b] = 1.0;
            adj[b * nodes + a] = 1.0;
            edges += 1;
        }
    }
    kipf_normalise(&mut adj, nodes);
    constants.adj_norm = adj;
    let mut model = Model::new(ModelKind::TcGcnSelf, DIMS, ModelSizes::COMPACT, constants).unwrap();
    let params = model.initial_params(1);
    let mut group = c.benchmark_group("tc-gcn-self-compact-adjacency");
    for batch in ADJACENCY_BATCHES {
        let visual: Vec<f32> = (0..batch * DIMS.visual_len).map(|_| rng.random()).collect();
        let scores: Vec<f32> = (0..batch * DIMS.detections_len())
            .map(|_| rng.random())
            .collect();
        let targets: Vec<u32> = (0..batch).map(|i| (i % nodes) as u32).collect();
        let inputs = ModelInputs {
            batch,
            visual: &visual,
            scores: &scores,
            targets: &targets,
        };
        let (mut logits, mut values) = (vec![0.0; batch * DIMS.num_actions], vec![0.0; batch]);
        let (d_logits, d_values) = (vec![0.01; logits.len()], vec![0.01; batch]);
        let mut grads = vec![0.0; params.len()];
        let mut workspace = Workspace::new();
        group.throughput(Throughput::Elements(batch as u64));
        for products in [AdjacencyProducts::Dense, AdjacencyProducts::Sparse] {
            model.set_adjacency_products(products);
            let id = adjacency_id(products, batch);
            group.bench_function(BenchmarkId::new(format!("{products:?}"), batch), |b| {
                b.iter_custom(|iters| {
                    let mut step = TrainingStep {
                        params: &params,
                        inputs,
                        logits: &mut logits,
                        values: &mut values,
                        d_logits: &d_logits,
                        d_values: &d_values,
                        grads: &mut grads,
                        workspace: &mut workspace,
                    };
                    time_forward_backward(&model, &mut step, &id, iters)
                })
            });
        }
    }
    group.finish();
}

fn print_adjacency_table() {
    println!(
        "
TC-GCN-self compact forward+backward, products with Â dense or sparse (71 edges):"
    );
    println!(
        "{:>5} {:>14} {:>14} {:>8}",
        "batch", "dense frames/s", "sparse frames/s", "sparse/dense"
    );
    for batch in ADJACENCY_BATCHES {
        let (Some(dense), Some(sparse)) = (
            seconds_per_iter(&adjacency_id(AdjacencyProducts::Dense, batch)),
            seconds_per_iter(&adjacency_id(AdjacencyProducts::Sparse, batch)),
        ) else {
            continue;
        };
        println!(
            "{:>5} {:>14.0} {:>14.0} {:>7.2}x",
            batch,
            batch as f64 / dense,
            batch as f64 / sparse,
            dense / sparse
        );
    }
}

/// The reference GEMM shape (m, k, n) for a case: the product that dominates its kind
/// of branch, read from the registry.
fn reference_shape(kind: ModelKind, sizes: &ModelSizes, batch: usize) -> (usize, usize, usize) {
    if kind.target_graph().is_some() {
        // The residual layers' feature transform, `[N B, G_t + 2] x [G_t + 2, G_t]`
        // (TC-GCN-self does it twice, for W and W_self).
        (
            batch * DIMS.num_nodes,
            sizes.node_hidden + 2,
            sizes.node_hidden,
        )
    } else if kind.uses_graph() {
        // The GCN's second layer.
        (batch * DIMS.num_nodes, sizes.gcn_hidden, sizes.gcn_hidden)
    } else {
        // The visual embedding.
        (batch, DIMS.visual_len, sizes.embed)
    }
}

fn gemm_id(shape: (usize, usize, usize)) -> String {
    format!("gemm/{}x{}x{}", shape.0, shape.1, shape.2)
}

fn bench_gemms(c: &mut Criterion) {
    let mut shapes = Vec::new();
    for sizes in [ModelSizes::COMPACT, ModelSizes::PAPER] {
        for kind in [ModelKind::A3c, ModelKind::Gcn, ModelKind::TcGcn] {
            for batch in BATCHES {
                let shape = reference_shape(kind, &sizes, batch);
                if !shapes.contains(&shape) {
                    shapes.push(shape);
                }
            }
        }
    }
    let mut group = c.benchmark_group("gemm");
    for (m, k, n) in shapes {
        // Row-major operands, like the model's activations and weights.
        let lhs: Vec<f32> = (0..m * k).map(|i| (i % 11) as f32 * 0.1).collect();
        let rhs: Vec<f32> = (0..k * n).map(|i| (i % 13) as f32 * 0.1).collect();
        let mut dst = vec![0.0f32; m * n];
        let id = gemm_id((m, k, n));
        group.throughput(Throughput::Elements((2 * m * k * n) as u64));
        group.bench_function(format!("{m}x{k}x{n}"), |b| {
            b.iter_custom(|iters| {
                let start = Instant::now();
                for _ in 0..iters {
                    matmul(
                        MatMut::from_column_major_slice_mut(&mut dst, n, m).transpose_mut(),
                        Accum::Replace,
                        MatRef::from_row_major_slice(&lhs, m, k),
                        MatRef::from_row_major_slice(&rhs, k, n),
                        1.0,
                        Par::Seq,
                    );
                    black_box(&dst);
                }
                let elapsed = start.elapsed();
                record(&id, iters, elapsed);
                elapsed
            })
        });
    }
    group.finish();
}

fn print_table() {
    println!(
        "\nFLOPs per frame (2 per multiply-add), observation dims V=1088 C=29 D=50 N=53 |A|=5:"
    );
    for sizes in [ModelSizes::COMPACT, ModelSizes::PAPER] {
        for kind in [ModelKind::A3c, ModelKind::Gcn, ModelKind::TcGcn] {
            let (forward, backward) = flops_per_frame(kind, &DIMS, &sizes);
            let (call_forward, call_backward) = flops_per_call(kind, &DIMS, &sizes);
            println!(
                "  {:>4} {:<7}: forward {:>8.3} MFLOP, backward {:>8.3} MFLOP per frame; + {:.3} / {:.3} MFLOP per call",
                kind.slug(),
                preset_name(&sizes),
                forward as f64 / 1e6,
                backward as f64 / 1e6,
                call_forward as f64 / 1e6,
                call_backward as f64 / 1e6
            );
        }
    }
    println!(
        "\n{:<8} {:<8} {:>5} {:<17} {:>12} {:>12} {:>7} {:>10}",
        "model", "preset", "batch", "pass", "samples/s", "bound", "ratio", "GEMM GF/s"
    );
    for sizes in [ModelSizes::COMPACT, ModelSizes::PAPER] {
        for kind in [ModelKind::A3c, ModelKind::Gcn, ModelKind::TcGcn] {
            let (forward, backward) = flops_per_frame(kind, &DIMS, &sizes);
            let (call_forward, call_backward) = flops_per_call(kind, &DIMS, &sizes);
            for batch in BATCHES {
                let shape = reference_shape(kind, &sizes, batch);
                let Some(gemm_seconds) = seconds_per_iter(&gemm_id(shape)) else {
                    continue;
                };
                let gemm_rate = (2 * shape.0 * shape.1 * shape.2) as f64 / gemm_seconds;
                let training = (forward + backward) as f64
                    + (call_forward + call_backward) as f64 / batch as f64;
                for (mode, flops) in [
                    (
                        "forward",
                        forward as f64 + call_forward as f64 / batch as f64,
                    ),
                    ("forward+backward", training),
                    ("fwd+bwd 2 threads", training / 2.0),
                ] {
                    let Some(seconds) = seconds_per_iter(&model_id(kind, &sizes, mode, batch))
                    else {
                        continue;
                    };
                    let measured = batch as f64 / seconds;
                    let bound = gemm_rate / flops;
                    println!(
                        "{:<8} {:<8} {:>5} {:<17} {:>12.0} {:>12.0} {:>6.0}% {:>10.1}",
                        kind.slug(),
                        preset_name(&sizes),
                        batch,
                        mode,
                        measured,
                        bound,
                        100.0 * measured / bound,
                        gemm_rate / 1e9
                    );
                }
            }
        }
    }
}

fn main() {
    let mut criterion = Criterion::default()
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500))
        .sample_size(10)
        .configure_from_args();
    bench_gemms(&mut criterion);
    bench_models(&mut criterion);
    bench_adjacency_products(&mut criterion);
    criterion.final_summary();
    print_table();
    print_adjacency_table();
}
