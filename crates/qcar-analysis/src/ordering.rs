//! Reverse Cuthill-McKee: a bandwidth-reducing ordering of a structurally symmetric
//! pattern, so that chains, ladders and the like become banded. faer has fill-reducing
//! orderings (AMD, COLAMD) but none that minimises bandwidth.

/// The adjacency of an `n`-vertex graph in compressed form: the neighbours of `v` are
/// `adj[start[v]..start[v + 1]]` (no self loops).
#[derive(Debug, Clone)]
pub struct Graph {
    pub start: Vec<usize>,
    pub adj: Vec<usize>,
}

impl Graph {
    /// The symmetrised graph of a column-compressed pattern (`col_ptr`, `row_idx`),
    /// diagonal entries dropped, duplicates kept out.
    pub fn from_pattern(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Graph {
        let mut degree = vec![0usize; n];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    degree[i] += 1;
                    degree[j] += 1;
                }
            }
        }
        let mut start = vec![0usize; n + 1];
        for v in 0..n {
            start[v + 1] = start[v] + degree[v];
        }
        let mut fill = start[..n].to_vec();
        let mut adj = vec![0usize; start[n]];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    adj[fill[i]] = j;
                    fill[i] += 1;
                    adj[fill[j]] = i;
                    fill[j] += 1;
                }
            }
        }
        // Each edge (i, j) with both (i, j) and (j, i) in the pattern went in twice.
        let mut out_start = vec![0usize; n + 1];
        let mut out = Vec::with_capacity(adj.len() / 2 + n);
        for v in 0..n {
            let nb = &mut adj[start[v]..start[v + 1]];
            nb.sort_unstable();
            let mut last = usize::MAX;
            for &u in nb.iter() {
                if u != last {
                    out.push(u);
                    last = u;
                }
            }
            out_start[v + 1] = out.len();
        }
        Graph {
            start: out_start,
            adj: out,
        }
    }

    fn neighbours(&self, v: usize) -> &[usize] {
        &self.adj[self.start[v]..self.start[v + 1]]
    }

    fn degree(&self, v: usize) -> usize {
        self.start[v + 1] - self.start[v]
    }
}

/// The reverse Cuthill-McKee order of `graph`: `order[new] = old`. Every connected
/// component starts at a pseudo-peripheral vertex (George and Liu's search), and
/// components follow one another, so the bandwidth is that of the worst component.
pub fn reverse_cuthill_mckee(graph: &Graph) -> Vec<usize> {
    let n = graph.start.len() - 1;
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    // Scratch for the pseudo-peripheral search: BFS levels, reset per search.
    let mut level = vec![usize::MAX; n];
    let mut visited = Vec::new();
    for seed in 0..n {
        if placed[seed] {
            continue;
        }
        let root = pseudo_peripheral(graph, seed, &mut level, &mut visited);
        // Cuthill-McKee from `root`: BFS, each vertex's new neighbours by degree.
        let first = order.len();
        order.push(root);
        placed[root] = true;
        let mut head = first;
        while head < order.len() {
            let v = order[head];
            head += 1;
            let from = order.len();
            for &u in graph.neighbours(v) {
                if !placed[u] {
                    placed[u] = true;
                    order.push(u);
                }
            }
            order[from..].sort_by_key(|&u| (graph.degree(u), u));
        }
    }
    order.reverse();
    order
}

/// A vertex of high eccentricity in `seed`'s component: BFS from the current candidate,
/// move to a least-degree vertex of the last level, repeat while the depth grows.
fn pseudo_peripheral(
    graph: &Graph,
    seed: usize,
    level: &mut [usize],
    visited: &mut Vec<usize>,
) -> usize {
    let mut root = seed;
    let mut depth = bfs_depth(graph, root, level, visited);
    loop {
        let candidate = visited
            .iter()
            .copied()
            .filter(|&v| level[v] == depth)
            .min_by_key(|&v| (graph.degree(v), v))
            .expect("the last level is not empty");
        for &v in visited.iter() {
            level[v] = usize::MAX;
        }
        let d = bfs_depth(graph, candidate, level, visited);
        if d > depth {
            root = candidate;
            depth = d;
        } else {
            for &v in visited.iter() {
                level[v] = usize::MAX;
            }
            visited.clear();
            return root;
        }
    }
}

/// Breadth-first levels from `root` into `level`; the visited vertices in `visited`.
/// Returns the deepest level.
fn bfs_depth(graph: &Graph, root: usize, level: &mut [usize], visited: &mut Vec<usize>) -> usize {
    visited.clear();
    visited.push(root);
    level[root] = 0;
    let mut head = 0;
    let mut depth = 0;
    while head < visited.len() {
        let v = visited[head];
        head += 1;
        let lv = level[v];
        depth = depth.max(lv);
        for &u in graph.neighbours(v) {
            if level[u] == usize::MAX {
                level[u] = lv + 1;
                visited.push(u);
            }
        }
    }
    depth
}

/// A nested-dissection order of `graph` (`order[new] = old`), George's automatic nested
/// dissection: each connected part of more than `leaf` vertices is split by a level of the
/// breadth-first level structure from a pseudo-peripheral vertex (the smallest level that
/// leaves both sides at least a quarter of the part, thinned of vertices with no
/// neighbour on the far side), the two sides are ordered recursively, and the separator
/// comes after them. Parts of at most `leaf` vertices are kept in reverse Cuthill-McKee
/// order (their fill is bounded by `leaf^2` either way).
///
/// Hand-written: faer has AMD and COLAMD but no nested dissection, and METIS, the
/// standard one, is C (its Rust bindings need libclang to build). The supernodal
/// factorisation chooses between this order and AMD by the predicted flops, so a graph on
/// which level separators are poor (an expander-like random network) keeps AMD.
pub fn nested_dissection(graph: &Graph, leaf: usize) -> Vec<usize> {
    enum Task {
        Dissect(Vec<usize>),
        Emit(Vec<usize>),
    }
    let n = graph.start.len() - 1;
    let leaf = leaf.max(1);
    let mut order = Vec::with_capacity(n);
    // `part[v]` is the id of the task that holds `v` now; `level[v]` its BFS level.
    let mut part = vec![u32::MAX; n];
    let mut level = vec![u32::MAX; n];
    let mut next_id = 0u32;
    let mut stack = vec![Task::Dissect((0..n).collect())];
    let mut queue = Vec::new();
    while let Some(task) = stack.pop() {
        let vs = match task {
            Task::Emit(vs) => {
                order.extend(vs);
                continue;
            }
            Task::Dissect(vs) => vs,
        };
        if vs.is_empty() {
            continue;
        }
        let id = next_id;
        next_id += 1;
        for &v in &vs {
            part[v] = id;
        }
        // The component of vs[0] within the part, by BFS.
        let bfs = |root: usize, level: &mut [u32], queue: &mut Vec<usize>| -> u32 {
            queue.clear();
            queue.push(root);
            level[root] = 0;
            let mut head = 0;
            let mut depth = 0;
            while head < queue.len() {
                let v = queue[head];
                head += 1;
                depth = depth.max(level[v]);
                for &u in graph.neighbours(v) {
                    if part[u] == id && level[u] == u32::MAX {
                        level[u] = level[v] + 1;
                        queue.push(u);
                    }
                }
            }
            depth
        };
        let reset = |level: &mut [u32], queue: &[usize]| {
            for &v in queue {
                level[v] = u32::MAX;
            }
        };
        let mut depth = bfs(vs[0], &mut level, &mut queue);
        if queue.len() < vs.len() {
            // Disconnected: every component found in one pass, each dissected on its own.
            let mut components = vec![queue.clone()];
            let mut visited = queue.clone();
            for &v in &vs {
                if level[v] == u32::MAX {
                    bfs(v, &mut level, &mut queue);
                    visited.extend_from_slice(&queue);
                    components.push(queue.clone());
                }
            }
            reset(&mut level, &visited);
            stack.extend(components.into_iter().map(Task::Dissect));
            continue;
        }
        if vs.len() <= leaf {
            reset(&mut level, &queue);
            order.extend(local_rcm(graph, &vs, &part, id));
            continue;
        }
        // A pseudo-peripheral root: move to a least-degree vertex of the deepest level
        // while the depth grows (a few BFS at most).
        for _ in 0..8 {
            let candidate = queue
                .iter()
                .copied()
                .filter(|&v| level[v] == depth)
                .min_by_key(|&v| (graph.degree(v), v))
                .expect("the last level is not empty");
            reset(&mut level, &queue);
            let d = bfs(candidate, &mut level, &mut queue);
            if d <= depth {
                break;
            }
            depth = d;
        }
        if depth < 2 {
            // No level separates anything: a clique-like part, ordered as a leaf.
            reset(&mut level, &queue);
            order.extend(local_rcm(graph, &vs, &part, id));
            continue;
        }
        let mut counts = vec![0usize; depth as usize + 1];
        for &v in &queue {
            counts[level[v] as usize] += 1;
        }
        let total = vs.len();
        let mut below = 0usize;
        let mut best: Option<(usize, usize)> = None; // (size, level)
        for (k, &c) in counts.iter().enumerate() {
            if k > 0 && k < depth as usize {
                let above = total - below - c;
                let balanced = 5 * below.min(above) >= 2 * (total - c);
                if balanced && best.is_none_or(|(size, _)| c < size) {
                    best = Some((c, k));
                }
            }
            below += c;
        }
        let k = match best {
            Some((_, k)) => k as u32,
            // No balanced level: the median one.
            None => {
                let mut seen = 0;
                let mut k = 1;
                for (j, &c) in counts.iter().enumerate() {
                    seen += c;
                    if 2 * seen >= total {
                        k = j.clamp(1, depth as usize - 1);
                        break;
                    }
                }
                k as u32
            }
        };
        let (mut a, mut b, mut sep) = (Vec::new(), Vec::new(), Vec::new());
        for &v in &queue {
            match level[v].cmp(&k) {
                std::cmp::Ordering::Less => a.push(v),
                std::cmp::Ordering::Greater => b.push(v),
                std::cmp::Ordering::Equal => {
                    // Thinning: a separator vertex with no neighbour beyond the level is
                    // not needed to separate, and joins the near side.
                    if graph
                        .neighbours(v)
                        .iter()
                        .any(|&u| part[u] == id && level[u] == k + 1)
                    {
                        sep.push(v);
                    } else {
                        a.push(v);
                    }
                }
            }
        }
        reset(&mut level, &queue);
        stack.push(Task::Emit(sep));
        stack.push(Task::Dissect(b));
        stack.push(Task::Dissect(a));
    }
    order
}

/// Reverse Cuthill-McKee within one part (`part[v] == id`) of `graph`.
fn local_rcm(graph: &Graph, vs: &[usize], part: &[u32], id: u32) -> Vec<usize> {
    let mut out = Vec::with_capacity(vs.len());
    let mut placed: Vec<usize> = Vec::new();
    let mut seen = std::collections::HashSet::with_capacity(vs.len());
    for &seed in vs {
        if !seen.insert(seed) {
            continue;
        }
        placed.push(seed);
        let mut head = placed.len() - 1;
        while head < placed.len() {
            let v = placed[head];
            head += 1;
            let from = placed.len();
            for &u in graph.neighbours(v) {
                if part[u] == id && seen.insert(u) {
                    placed.push(u);
                }
            }
            placed[from..].sort_by_key(|&u| (graph.degree(u), u));
        }
    }
    out.extend(placed.into_iter().rev());
    out
}

/// The order [`reverse_cuthill_mckee`] gives, found in `O(nnz)` without building the
/// graph, where every vertex of the structurally symmetric pattern has at most two
/// neighbours and no component is a cycle (a chain, or several): `None` otherwise. A
/// path's pseudo-peripheral vertex is the end farther from the seed (the lower-numbered
/// end on a tie, the seed itself if it is an end), and Cuthill-McKee from it is the walk
/// along the path, so this returns exactly RCM's order (tested against it), at a
/// fraction of its cost on a million-coordinate chain.
pub fn path_order(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Option<Vec<usize>> {
    const NONE: usize = usize::MAX;
    // Up to two distinct neighbours per vertex, from both (i, j) and (j, i).
    let mut nb = vec![[NONE; 2]; n];
    let mut add = |v: usize, u: usize| -> bool {
        let slot = &mut nb[v];
        if slot[0] == u || slot[1] == u {
            true
        } else if slot[0] == NONE {
            slot[0] = u;
            true
        } else if slot[1] == NONE {
            slot[1] = u;
            true
        } else {
            false
        }
    };
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j && !(add(i, j) && add(j, i)) {
                return None;
            }
        }
    }
    let degree = |v: usize| nb[v].iter().filter(|&&u| u != NONE).count();
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    for seed in 0..n {
        if placed[seed] {
            continue;
        }
        let root = if degree(seed) <= 1 {
            seed
        } else {
            // The two ends and their distances from the seed (a cycle never ends: it is
            // caught by counting the steps).
            let mut ends = [(0usize, seed); 2];
            for (side, end) in ends.iter_mut().enumerate() {
                let (mut prev, mut v, mut steps) = (seed, nb[seed][side], 1usize);
                loop {
                    let next = nb[v].iter().copied().find(|&u| u != NONE && u != prev);
                    match next {
                        Some(u) if u == seed || steps > n => return None,
                        Some(u) => (prev, v, steps) = (v, u, steps + 1),
                        None => break,
                    }
                }
                *end = (steps, v);
            }
            let [(da, a), (db, b)] = ends;
            if da > db || (da == db && a < b) { a } else { b }
        };
        // Cuthill-McKee from the root: the walk along the path.
        let first = order.len();
        let (mut prev, mut v) = (NONE, root);
        loop {
            order.push(v);
            match nb[v].iter().copied().find(|&u| u != NONE && u != prev) {
                Some(u) => (prev, v) = (v, u),
                None => break,
            }
        }
        for &v in &order[first..] {
            if placed[v] {
                return None;
            }
            placed[v] = true;
        }
    }
    order.reverse();
    Some(order)
}

/// The lower and upper bandwidth of a pattern under the symmetric permutation with
/// `inverse[old] = new`.
pub fn bandwidths(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
    inverse: &[usize],
) -> (usize, usize) {
    let (mut kl, mut ku) = (0, 0);
    for j in 0..n {
        let nj = inverse[j];
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            let ni = inverse[i];
            if ni > nj {
                kl = kl.max(ni - nj);
            } else {
                ku = ku.max(nj - ni);
            }
        }
    }
    (kl, ku)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A column-compressed symmetric pattern from an edge list, diagonal included.
    fn pattern(n: usize, edges: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>) {
        let mut cols: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for &(a, b) in edges {
            cols[a].push(b);
            cols[b].push(a);
        }
        let mut col_ptr = vec![0];
        let mut row_idx = Vec::new();
        for mut c in cols {
            c.sort_unstable();
            c.dedup();
            row_idx.extend(c);
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx)
    }

    fn inverse(order: &[usize]) -> Vec<usize> {
        let mut inv = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            inv[old] = new;
        }
        inv
    }

    #[test]
    fn a_scrambled_chain_becomes_tridiagonal() {
        let n = 50;
        // The chain visits the vertices in the order 7 k mod 50 (7 is prime to 50).
        let path: Vec<usize> = (0..n).map(|k| (7 * k) % n).collect();
        let edges: Vec<(usize, usize)> = path.windows(2).map(|w| (w[0], w[1])).collect();
        let (cp, ri) = pattern(n, &edges);
        let identity: Vec<usize> = (0..n).collect();
        assert!(bandwidths(n, &cp, &ri, &identity).0 > 1);
        let order = reverse_cuthill_mckee(&Graph::from_pattern(n, &cp, &ri));
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, identity, "a permutation");
        assert_eq!(bandwidths(n, &cp, &ri, &inverse(&order)), (1, 1));
    }

    #[test]
    fn components_and_isolated_vertices_are_all_ordered() {
        let n = 9;
        let edges = [(0, 4), (4, 8), (2, 6)];
        let (cp, ri) = pattern(n, &edges);
        let order = reverse_cuthill_mckee(&Graph::from_pattern(n, &cp, &ri));
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        assert_eq!(bandwidths(n, &cp, &ri, &inverse(&order)), (1, 1));
    }

    #[test]
    fn the_path_walk_is_the_rcm_order() {
        // Scrambled chains, several of them, isolated vertices, seeds in the middle.
        for (n, step, cut) in [(50, 7, 50), (50, 7, 23), (31, 3, 10), (9, 2, 4), (1, 1, 1)] {
            let path: Vec<usize> = (0..n).map(|k| (step * k) % n).collect();
            let edges: Vec<(usize, usize)> = path
                .windows(2)
                .enumerate()
                .filter(|(k, _)| (k + 1) % cut != 0)
                .map(|(_, w)| (w[0], w[1]))
                .collect();
            let (cp, ri) = pattern(n, &edges);
            let rcm = reverse_cuthill_mckee(&Graph::from_pattern(n, &cp, &ri));
            assert_eq!(
                path_order(n, &cp, &ri),
                Some(rcm),
                "n {n} step {step} cut {cut}"
            );
        }
        // A vertex of degree 3, a cycle: not paths.
        let (cp, ri) = pattern(4, &[(0, 1), (0, 2), (0, 3)]);
        assert_eq!(path_order(4, &cp, &ri), None);
        let (cp, ri) = pattern(5, &[(0, 1), (1, 2), (2, 0), (3, 4)]);
        assert_eq!(path_order(5, &cp, &ri), None);
        let (cp, ri) = pattern(5, &[(3, 4), (0, 1), (1, 2), (2, 0)]);
        assert_eq!(path_order(5, &cp, &ri), None);
    }

    #[test]
    fn a_ladder_has_bandwidth_two() {
        // Two rails of 20 with rungs: the RCM bandwidth of a ladder is 2.
        let n = 40;
        let mut edges = Vec::new();
        for k in 0..20 {
            edges.push((k, k + 20));
            if k + 1 < 20 {
                edges.push((k, k + 1));
                edges.push((k + 20, k + 21));
            }
        }
        let (cp, ri) = pattern(n, &edges);
        let order = reverse_cuthill_mckee(&Graph::from_pattern(n, &cp, &ri));
        let (kl, ku) = bandwidths(n, &cp, &ri, &inverse(&order));
        assert!(kl <= 2 && ku <= 2, "({kl}, {ku})");
    }
}
