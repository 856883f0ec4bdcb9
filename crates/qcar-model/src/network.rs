//! The network graph: coordinates (and ground) as nodes, elements as edges. Used to find
//! coordinates that no spring ties to ground or to an input (rigid-body motion).

use crate::model::{CoordKind, Coordinate, Element, ElementKind};
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::visit::Dfs;

/// A node of the network: a coordinate (index into `Model::coords`) or ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetworkNode {
    Ground,
    Coord(usize),
}

/// The element graph. Node `0` is ground, node `i + 1` is coordinate `i`; each edge carries
/// the index of the element that joins its ends. An element acting on a combination of
/// several coordinates joins all of them (and ground if it is grounded).
#[derive(Debug, Clone)]
pub struct Network {
    pub graph: UnGraph<NetworkNode, usize>,
}

impl Network {
    pub fn build(coords: &[Coordinate], elements: &[Element], grounded: &[bool]) -> Network {
        let mut graph = UnGraph::with_capacity(coords.len() + 1, elements.len());
        graph.add_node(NetworkNode::Ground);
        for i in 0..coords.len() {
            graph.add_node(NetworkNode::Coord(i));
        }
        for (e, element) in elements.iter().enumerate() {
            let mut ends: Vec<NodeIndex> = element
                .form
                .terms
                .iter()
                .map(|&(i, _)| NodeIndex::new(i + 1))
                .collect();
            // An element whose `d` changes under a rigid translation of every coordinate
            // (its coefficients do not sum to zero) also holds against ground.
            let sum: f64 = element.form.terms.iter().map(|&(_, c)| c).sum();
            let size: f64 = element.form.terms.iter().map(|&(_, c)| c.abs()).sum();
            if grounded[e] || sum.abs() > 1e-12 * size {
                ends.push(NodeIndex::new(0));
            }
            for pair in ends.windows(2) {
                graph.add_edge(pair[0], pair[1], e);
            }
        }
        Network { graph }
    }

    /// Coordinates that no chain of springs connects to ground or to a prescribed
    /// coordinate: their static position is undetermined (a rigid-body mode of `K`).
    pub fn floating_coordinates(&self, coords: &[Coordinate], elements: &[Element]) -> Vec<usize> {
        let stiff = petgraph::visit::EdgeFiltered::from_fn(&self.graph, |edge| {
            elements[*edge.weight()].kind == ElementKind::Spring
        });
        let mut anchored = vec![false; coords.len()];
        let mut starts = vec![NodeIndex::new(0)];
        starts.extend(
            coords
                .iter()
                .enumerate()
                .filter(|(_, c)| c.kind == CoordKind::Input)
                .map(|(i, _)| NodeIndex::new(i + 1)),
        );
        for start in starts {
            let mut dfs = Dfs::new(&stiff, start);
            while let Some(node) = dfs.next(&stiff) {
                if let NetworkNode::Coord(i) = self.graph[node] {
                    anchored[i] = true;
                }
            }
        }
        (0..coords.len()).filter(|&i| !anchored[i]).collect()
    }
}
