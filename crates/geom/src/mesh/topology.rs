//! Mesh checks: welding, degenerate and duplicate faces, open and non-manifold edges,
//! orientation and shells. The result decides how signed distance gets its sign.

use super::TriMesh;
use glam::Vec3;
use std::collections::HashMap;
use std::fmt;

/// What [`check_mesh`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshCheck {
    /// Vertices in the file.
    pub vertices: usize,
    /// Vertices after merging those at the same position.
    pub welded_vertices: usize,
    /// Triangles in the file.
    pub triangles: usize,
    /// Triangles with (near) zero area or a repeated corner.
    pub degenerate_triangles: usize,
    /// Triangles that repeat another one's corners (in any order).
    pub duplicate_triangles: usize,
    /// Edges used by one triangle only (holes, open borders).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles run the same way along them (one face is flipped).
    pub misoriented_edges: usize,
    /// Connected pieces of the surface.
    pub shells: usize,
    /// Signed volume enclosed (positive when the faces point outwards).
    pub volume: f64,
}

impl MeshCheck {
    /// True when, after welding and dropping degenerate faces, every edge has exactly two
    /// consistently oriented faces and nothing repeats: each shell is a closed oriented surface,
    /// where pseudo-normal signs are exact.
    pub fn is_closed_and_oriented(&self) -> bool {
        self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.misoriented_edges == 0
            && self.duplicate_triangles == 0
    }
}

impl fmt::Display for MeshCheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} vertices ({} after welding), {} triangles, {} shell{}; {} degenerate, {} duplicate triangles; {} open, {} non-manifold, {} misoriented edges; volume {:.6} m³",
            self.vertices,
            self.welded_vertices,
            self.triangles,
            self.shells,
            if self.shells == 1 { "" } else { "s" },
            self.degenerate_triangles,
            self.duplicate_triangles,
            self.boundary_edges,
            self.non_manifold_edges,
            self.misoriented_edges,
            self.volume
        )
    }
}

/// A mesh reduced to what matters for topology: welded vertices and the kept triangles.
#[derive(Debug, Clone)]
pub struct WeldedMesh {
    /// Unique positions.
    pub positions: Vec<Vec3>,
    /// Kept (non-degenerate, non-duplicate) triangles over `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// For each kept triangle, its index in the original mesh.
    pub original_triangle: Vec<u32>,
}

/// Merges bit-identical positions (−0.0 and 0.0 count as one): the distinct positions in order
/// of first appearance, and each input position's index among them.
pub fn weld_positions(points: &[Vec3]) -> (Vec<Vec3>, Vec<u32>) {
    let mut map: HashMap<[u32; 3], u32> = HashMap::with_capacity(points.len());
    let mut positions = Vec::new();
    let remap = points
        .iter()
        .map(|p| {
            let key = (*p + Vec3::ZERO).to_array().map(f32::to_bits);
            *map.entry(key).or_insert_with(|| {
                positions.push(*p);
                (positions.len() - 1) as u32
            })
        })
        .collect();
    (positions, remap)
}

/// Merges vertices with bit-identical positions and drops degenerate and duplicate triangles.
pub fn weld(mesh: &TriMesh) -> (WeldedMesh, usize, usize) {
    let (positions, remap) = weld_positions(mesh.positions());
    let (mut degenerate, mut duplicate) = (0, 0);
    let mut seen: HashMap<[u32; 3], ()> = HashMap::with_capacity(mesh.triangles().len());
    let mut triangles = Vec::with_capacity(mesh.triangles().len());
    let mut original = Vec::with_capacity(mesh.triangles().len());
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let w = tri.map(|i| remap[i as usize]);
        let [a, b, c] = w.map(|i| positions[i as usize]);
        let area2 = (b - a).cross(c - a).length();
        let scale = (b - a).length().max((c - a).length()).max((c - b).length());
        if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] || area2 <= 1e-12 * scale * scale {
            degenerate += 1;
            continue;
        }
        let mut key = w;
        key.sort_unstable();
        if seen.insert(key, ()).is_some() {
            duplicate += 1;
            continue;
        }
        triangles.push(w);
        original.push(t as u32);
    }
    (
        WeldedMesh {
            positions,
            triangles,
            original_triangle: original,
        },
        degenerate,
        duplicate,
    )
}

/// Checks a mesh's topology.
pub fn check_mesh(mesh: &TriMesh) -> MeshCheck {
    let (welded, degenerate, duplicate) = weld(mesh);
    // Directed edge counts: key = (min, max), value = (count, sum of directions).
    let mut edges: HashMap<(u32, u32), (u32, i32)> =
        HashMap::with_capacity(welded.triangles.len() * 2);
    for t in &welded.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let (key, dir) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
            let e = edges.entry(key).or_insert((0, 0));
            e.0 += 1;
            e.1 += dir;
        }
    }
    let (mut boundary, mut non_manifold, mut misoriented) = (0, 0, 0);
    for &(count, dirs) in edges.values() {
        match count {
            1 => boundary += 1,
            2 => {
                if dirs != 0 {
                    misoriented += 1
                }
            }
            _ => non_manifold += 1,
        }
    }
    let volume = welded
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| welded.positions[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum();
    MeshCheck {
        vertices: mesh.positions().len(),
        welded_vertices: welded.positions.len(),
        triangles: mesh.triangles().len(),
        degenerate_triangles: degenerate,
        duplicate_triangles: duplicate,
        boundary_edges: boundary,
        non_manifold_edges: non_manifold,
        misoriented_edges: misoriented,
        shells: count_shells(welded.positions.len(), &welded.triangles),
        volume,
    }
}

fn count_shells(_vertices: usize, triangles: &[[u32; 3]]) -> usize {
    edge_connected_pieces(triangles)
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m as usize + 1)
}

/// For every triangle, the index of its piece: triangles are in one piece when a chain of shared
/// edges joins them (sharing only a vertex does not).
pub fn edge_connected_pieces(triangles: &[[u32; 3]]) -> Vec<u32> {
    let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let mut first_face: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 2);
    for (f, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            match first_face.entry((a.min(b), a.max(b))) {
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(f as u32);
                }
                std::collections::hash_map::Entry::Occupied(e) => {
                    let (x, y) = (find(&mut parent, *e.get()), find(&mut parent, f as u32));
                    parent[y as usize] = x;
                }
            }
        }
    }
    let mut label = vec![u32::MAX; triangles.len()];
    let mut next = 0;
    let mut out = Vec::with_capacity(triangles.len());
    for f in 0..triangles.len() as u32 {
        let r = find(&mut parent, f) as usize;
        if label[r] == u32::MAX {
            label[r] = next;
            next += 1;
        }
        out.push(label[r]);
    }
    out
}
