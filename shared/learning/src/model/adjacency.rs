//! Products with the normalised adjacency Â for the target-conditioned graph branch:
//! over Â's non-zero entries when it is sparse (every mined, dropped or random graph),
//! one dense GEMM otherwise (the fully connected graph). Both give the same values up
//! to float rounding.

use super::*;

/// `data` (at least `rows * cols` long) as a row-major `[rows, cols]` matrix.
pub(super) fn mat<T: Real>(data: &[T], rows: usize, cols: usize) -> MatRef<'_, T> {
    MatRef::from_row_major_slice(&data[..rows * cols], rows, cols)
}

/// `data` (at least `rows * cols` long) as a mutable row-major `[rows, cols]` matrix.
pub(super) fn mat_mut<T: Real>(data: &mut [T], rows: usize, cols: usize) -> MatMut<'_, T> {
    MatMut::from_row_major_slice_mut(&mut data[..rows * cols], rows, cols)
}

/// Which of `Â` and `Âᵀ` a product with the adjacency uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Transpose {
    No,
    Yes,
}

/// Above this share of non-zero entries the adjacency products stay dense GEMMs (the
/// fully connected graph); below it they run over the graph's edges only. A mined
/// graph's Â has about 3.7 non-zeros per row of 53 (self-loops included), 7% of its
/// entries, so the sparse product does about a fourteenth of the dense one's work.
const SPARSE_MAX_DENSITY: f64 = 0.25;

/// The non-zero entries of a square matrix, row by row: row `r`'s are
/// `entries[starts[r]..starts[r + 1]]`, as (column, value).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SparseRows<T> {
    starts: Vec<usize>,
    entries: Vec<(usize, T)>,
}

impl<T: Real> SparseRows<T> {
    /// The rows of the `n x n` row-major `matrix` (of its transpose with
    /// [`Transpose::Yes`]).
    fn of(matrix: &[T], n: usize, transpose: Transpose) -> SparseRows<T> {
        let at = |row: usize, col: usize| match transpose {
            Transpose::No => matrix[row * n + col],
            Transpose::Yes => matrix[col * n + row],
        };
        let mut starts = Vec::with_capacity(n + 1);
        let mut entries = Vec::new();
        starts.push(0);
        for row in 0..n {
            for col in 0..n {
                let value = at(row, col);
                if value != T::default() {
                    entries.push((col, value));
                }
            }
            starts.push(entries.len());
        }
        SparseRows { starts, entries }
    }

    /// The share of the matrix's entries that are non-zero.
    fn density(&self) -> f64 {
        let n = self.starts.len() - 1;
        self.entries.len() as f64 / (n * n).max(1) as f64
    }

    /// `out = M x` for `x` and `out` row-major with rows `row_len` long.
    fn times(&self, x: &[T], row_len: usize, out: &mut [T]) {
        for (row, out_row) in out.chunks_exact_mut(row_len).enumerate() {
            out_row.fill(T::default());
            for &(col, value) in &self.entries[self.starts[row]..self.starts[row + 1]] {
                let x_row = &x[col * row_len..(col + 1) * row_len];
                for (total, &v) in out_row.iter_mut().zip(x_row) {
                    *total += value * v;
                }
            }
        }
    }
}

/// `Â` and `Âᵀ` by rows, for a sparse enough adjacency (see [`SparseRows::of`]).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SparseAdjacency<T> {
    rows: SparseRows<T>,
    transposed_rows: SparseRows<T>,
}

impl<T: Real> SparseAdjacency<T> {
    /// The rows of `adj_norm` (`[nodes, nodes]`) and of its transpose.
    pub(super) fn of(adj_norm: &[T], nodes: usize) -> SparseAdjacency<T> {
        SparseAdjacency {
            rows: SparseRows::of(adj_norm, nodes, Transpose::No),
            transposed_rows: SparseRows::of(adj_norm, nodes, Transpose::Yes),
        }
    }

    /// The products a model uses by default: sparse when at most
    /// [`SPARSE_MAX_DENSITY`] of the entries are non-zero, else `None` (dense).
    pub(super) fn if_sparse(adj_norm: &[T], nodes: usize) -> Option<SparseAdjacency<T>> {
        let sparse = SparseAdjacency::of(adj_norm, nodes);
        (sparse.rows.density() <= SPARSE_MAX_DENSITY).then_some(sparse)
    }
}

/// How a TC-GCN multiplies by the adjacency Â (see [`Model::set_adjacency_products`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdjacencyProducts {
    /// Over the graph's edges when at most a quarter of Â's entries are non-zero (every
    /// mined or ablated graph), else dense: what a model starts with.
    Auto,
    /// Always one dense GEMM.
    Dense,
    /// Always over the non-zero entries.
    Sparse,
}

impl<T: Real> Model<T> {
    /// Chooses how the target graph's products with Â run. Every choice computes the
    /// same values up to float rounding; [`AdjacencyProducts::Auto`] (the default) is
    /// the fast one, the others let tests and benchmarks compare both paths.
    pub fn set_adjacency_products(&mut self, products: AdjacencyProducts) {
        let nodes = self.dims.num_nodes;
        self.adj_sparse = match products {
            AdjacencyProducts::Auto => SparseAdjacency::if_sparse(&self.adj_norm, nodes),
            AdjacencyProducts::Dense => None,
            AdjacencyProducts::Sparse => Some(SparseAdjacency::of(&self.adj_norm, nodes)),
        };
    }

    /// Whether the products with Â run over its non-zero entries.
    pub fn sparse_adjacency(&self) -> bool {
        self.adj_sparse.is_some()
    }

    /// `out = Â x` (`Âᵀ x` with [`Transpose::Yes`]) for `x`, `out` of `[N, row_len]`
    /// row-major: over the graph's edges when Â is sparse, else one dense GEMM. Both
    /// give the same values up to float rounding (a test checks it).
    pub(super) fn adjacency_times(
        &self,
        transpose: Transpose,
        x: &[T],
        row_len: usize,
        out: &mut [T],
    ) {
        let nodes = self.dims.num_nodes;
        if let Some(sparse) = &self.adj_sparse {
            let rows = match transpose {
                Transpose::No => &sparse.rows,
                Transpose::Yes => &sparse.transposed_rows,
            };
            rows.times(x, row_len, out);
            return;
        }
        let adjacency = mat(&self.adj_norm, nodes, nodes);
        let adjacency = match transpose {
            Transpose::No => adjacency,
            Transpose::Yes => adjacency.transpose(),
        };
        matmul(
            mat_mut(out, nodes, row_len),
            Accum::Replace,
            adjacency,
            mat(x, nodes, row_len),
            T::from_f64(1.0),
            self.par(nodes * nodes * row_len),
        );
    }
}
