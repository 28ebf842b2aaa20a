//! Repeated forward and backward passes allocate nothing once the workspace has seen
//! the batch size (the actor's and the learner's hot path). A counting global allocator
//! observes every allocation the test's own thread makes, faer's included (the models
//! run single-threaded here). It counts per thread: the test harness's other threads
//! allocate when they please (more so on a loaded machine), and a process-wide count
//! made this test fail now and then for allocations that were not the model's.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use learning::model::{ActingWeights, RolloutActivations};
use learning::{
    Model, ModelConstants, ModelDims, ModelInputs, ModelKind, ModelOutputs, ModelSizes, Workspace,
};

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn forward_and_backward_do_not_allocate_after_warm_up() {
    let dims = ModelDims {
        visual_len: 64,
        scores_len: 9,
        word_dim: 8,
        num_nodes: 11,
        num_actions: 5,
    };
    let sizes = ModelSizes {
        embed: 32,
        gcn_hidden: 48,
        joint_hidden: 32,
        node_hidden: 16,
    };
    for kind in ModelKind::ALL {
        let nodes = dims.num_nodes;
        let adj_norm = (0..nodes * nodes)
            .map(|i| if i % (nodes + 1) == 0 { 0.5 } else { 0.05 })
            .collect();
        let node_words = (0..nodes * dims.word_dim)
            .map(|i| (i as f32 * 0.3).sin())
            .collect();
        let model = Model::new(
            kind,
            dims,
            sizes,
            ModelConstants {
                node_words,
                adj_norm,
                node_detectors: (0..nodes)
                    .map(|n| (n % 2 == 0).then_some(n % dims.scores_len))
                    .collect(),
            },
        )
        .unwrap();
        let params = model.initial_params(1);
        let batch = 24;
        let visual: Vec<f32> = (0..batch * dims.visual_len)
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let scores: Vec<f32> = (0..batch * dims.detections_len())
            .map(|i| (i % 5) as f32 * 0.2)
            .collect();
        let targets: Vec<u32> = (0..batch as u32).map(|i| i % nodes as u32).collect();
        let inputs = ModelInputs {
            batch,
            visual: &visual,
            scores: &scores,
            targets: &targets,
        };
        let (mut logits, mut values) = (vec![0.0; batch * dims.num_actions], vec![0.0; batch]);
        let (d_logits, d_values) = (vec![0.1; batch * dims.num_actions], vec![0.1; batch]);
        let mut grads = vec![0.0; params.len()];
        let mut workspace = Workspace::new();
        let mut pass = |workspace: &mut Workspace<f32>, batch: usize| {
            let inputs = ModelInputs {
                batch,
                visual: &inputs.visual[..batch * dims.visual_len],
                scores: &inputs.scores[..batch * dims.detections_len()],
                targets: &inputs.targets[..batch],
            };
            let outputs = ModelOutputs {
                logits: &mut logits[..batch * dims.num_actions],
                values: &mut values[..batch],
            };
            model.forward(&params, workspace, inputs, outputs).unwrap();
            let gradients = (&d_logits[..batch * dims.num_actions], &d_values[..batch]);
            model
                .backward(&params, workspace, inputs, gradients, &mut grads)
                .unwrap();
        };
        pass(&mut workspace, batch);
        let before = allocations();
        for _ in 0..5 {
            pass(&mut workspace, batch);
            pass(&mut workspace, batch / 3); // smaller batches reuse the buffers too
        }
        let made = allocations() - before;
        assert_eq!(made, 0, "{kind:?}: {made} allocations in 10 warm passes");

        // Gathering a rollout's activations (4 steps of 6) and the backward on them.
        let (steps, step_batch) = (4, batch / 4);
        let mut activations = RolloutActivations::new();
        let mut rollout = |activations: &mut RolloutActivations<f32>,
                           workspace: &mut Workspace<f32>| {
            activations.begin(ActingWeights::of(1, &params), steps, step_batch);
            for t in 0..steps {
                let rows = t * step_batch..(t + 1) * step_batch;
                let inputs = ModelInputs {
                    batch: step_batch,
                    visual: &visual[rows.start * dims.visual_len..rows.end * dims.visual_len],
                    scores: &scores
                        [rows.start * dims.detections_len()..rows.end * dims.detections_len()],
                    targets: &targets[rows],
                };
                let outputs = ModelOutputs {
                    logits: &mut logits[..step_batch * dims.num_actions],
                    values: &mut values[..step_batch],
                };
                model.forward(&params, workspace, inputs, outputs).unwrap();
                activations.store_step(
                    &model,
                    workspace,
                    &logits[..step_batch * dims.num_actions],
                    &values[..step_batch],
                );
            }
            assert!(activations.holds(ActingWeights::of(1, &params), steps, step_batch));
            let (gathered, _, _) = activations.parts();
            model
                .backward(
                    &params,
                    gathered,
                    inputs,
                    (&d_logits, &d_values),
                    &mut grads,
                )
                .unwrap();
        };
        rollout(&mut activations, &mut workspace);
        let before = allocations();
        for _ in 0..5 {
            rollout(&mut activations, &mut workspace);
        }
        let made = allocations() - before;
        assert_eq!(
            made, 0,
            "{kind:?}: {made} allocations in 5 warm gathered rollouts"
        );
    }
}
