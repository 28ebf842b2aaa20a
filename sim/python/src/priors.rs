//! `_native.priors`: the model's constant inputs of a world, as a Python GCN or
//! TC-GCN needs them: the knowledge graph in use (nodes, edges, the raw and the
//! Kipf-normalised adjacency), the category names' word vectors, each category's
//! detector index, and each room's known and novel categories (the world layout's
//! split, which the spread bathroom changes).

use crate::errors::{guard, invalid};
use crate::spec::{name_vectors, parse_world};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::RoomType;
use sim::catalog::{Class, NUM_CATEGORIES};
use sim::env::ObjectSplit;
use sim::graph::{GraphVariant, KnowledgeGraph};

/// The priors of a world as a dict (see `priornav.Priors`).
#[pyfunction]
#[pyo3(signature = (world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, graph="mined".to_string(), graph_file=None))]
pub fn priors<'py>(
    py: Python<'py>,
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
    graph: String,
    graph_file: Option<std::path::PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let config = parse_world(world.as_deref(), world_file, world_seed)?;
        let variant: GraphVariant = graph.parse().map_err(invalid)?;
        let base = match &graph_file {
            Some(path) => KnowledgeGraph::load_json(path).map_err(invalid)?,
            None => py.detach(|| KnowledgeGraph::builtin_in(config.layout, world_seed)),
        };
        let knowledge = variant.apply(&base).map_err(invalid)?;
        let n = NUM_CATEGORIES;
        let mut adjacency = vec![0.0f32; n * n];
        let edges: Vec<(usize, usize)> = knowledge
            .edges()
            .into_iter()
            .map(|(a, b)| (a.index(), b.index()))
            .collect();
        for &(a, b) in &edges {
            adjacency[a * n + b] = 1.0;
            adjacency[b * n + a] = 1.0;
        }
        let words = name_vectors(&config)?;
        let dim = words.len() / n;
        let detector_index: Vec<i64> = config
            .detectors
            .category_detectors()
            .into_iter()
            .map(|d| d.map_or(-1, |d| d as i64))
            .collect();
        let split = |objects: ObjectSplit| -> PyResult<Bound<'py, PyDict>> {
            let rooms = PyDict::new(py);
            for room in RoomType::ALL {
                let names: Vec<&str> = objects
                    .categories(config.layout, room)
                    .iter()
                    .map(|c| c.name())
                    .collect();
                rooms.set_item(room.slug(), names)?;
            }
            Ok(rooms)
        };
        let out = PyDict::new(py);
        out.set_item("world", config.version.name())?;
        out.set_item("graph", variant.to_string())?;
        out.set_item(
            "categories",
            Class::categories().map(Class::name).collect::<Vec<_>>(),
        )?;
        out.set_item("edges", edges)?;
        out.set_item(
            "adjacency",
            PyArray1::from_vec(py, adjacency).reshape([n, n])?,
        )?;
        out.set_item(
            "adjacency_normalized",
            PyArray1::from_vec(py, knowledge.normalized_adjacency()).reshape([n, n])?,
        )?;
        out.set_item(
            "word_vectors",
            PyArray2::from_vec2(
                py,
                &words.chunks(dim).map(<[f32]>::to_vec).collect::<Vec<_>>(),
            )
            .map_err(crate::errors::internal)?,
        )?;
        out.set_item(
            "detector_classes",
            config
                .detectors
                .classes()
                .into_iter()
                .map(Class::name)
                .collect::<Vec<_>>(),
        )?;
        out.set_item("detector_index", PyArray1::from_vec(py, detector_index))?;
        out.set_item("known", split(ObjectSplit::Known)?)?;
        out.set_item("novel", split(ObjectSplit::Novel)?)?;
        Ok(out)
    })
}
