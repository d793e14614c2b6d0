//! Constrained Delaunay triangulation of 2D points (spade), for piecewise-affine warps.
//!
//! Every problem an input can have is reported as a [`CoreError`] before spade sees it, or
//! through spade's non-panicking calls (`can_add_constraint`, `try_add_constraint`): fewer than
//! three points, non-finite or out-of-range coordinates, duplicate points, all points on one
//! line, constraint indices out of range, degenerate constraints, constraints that cross.
//!
//! **Orientation.** Every returned triangle `[i, j, k]` has a positive signed area
//! `(pj − pi) × (pk − pi) > 0` in the coordinates as given: counter-clockwise with y up, which
//! for image points `(col, row)` (y down) is clockwise on screen — the raster core's "positive"
//! orientation.

use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, HasPosition, InsertionError, Point2, Triangulation};

use crate::error::{CoreError, Result, check_finite_f64, check_indices};
use crate::mem;

/// Bytes spade's triangulation takes per point at its peak, with a margin: its vertex, edge and
/// face lists (about 170 bytes a point once built; growing lists double their capacity), the
/// bulk load's working copies, and the returned triangles (24 bytes a point). Measured peak:
/// see `probe_covers_spade` in the tests.
const SPADE_BYTES_PER_POINT: usize = 512;

/// A point with its index in the caller's list.
#[derive(Debug, Clone, Copy)]
struct Vertex {
    pos: Point2<f64>,
    index: u32,
}

impl HasPosition for Vertex {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

fn insertion_error(err: InsertionError) -> CoreError {
    let why = match err {
        InsertionError::TooSmall => format!(
            "a coordinate is too close to zero for exact predicates (non-zero values must be ≥ {:e} in magnitude)",
            spade::MIN_ALLOWED_VALUE
        ),
        InsertionError::TooLarge => {
            format!(
                "a coordinate is too large (magnitudes must be ≤ {:e})",
                spade::MAX_ALLOWED_VALUE
            )
        }
        InsertionError::NAN => "a coordinate is NaN".to_string(),
    };
    CoreError::value("points", why)
}

/// Reports the first pair of equal points, by index.
fn check_duplicates(points: &[[f64; 2]]) -> Result<()> {
    // `+ 0.0` turns −0 into +0 so that the two compare equal and sort together.
    let key = |i: usize| [points[i][0] + 0.0, points[i][1] + 0.0];
    let mut order: Vec<usize> = mem::collect("points", "the duplicate check", points.len(), 0..points.len())?;
    order.sort_by(|&i, &j| {
        let (a, b) = (key(i), key(j));
        a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])).then(i.cmp(&j))
    });
    for w in order.windows(2) {
        if key(w[0]) == key(w[1]) {
            let (i, j) = (w[0].min(w[1]), w[0].max(w[1]));
            return Err(CoreError::value(
                "points",
                format!(
                    "points {i} and {j} are duplicates ({}, {})",
                    points[i][0], points[i][1]
                ),
            ));
        }
    }
    Ok(())
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether the closed segments `pq` and `rs` share a point other than a common endpoint.
fn segments_cross(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
    let shared = |a: [f64; 2]| a == r || a == s;
    let (d1, d2) = (orient(r, s, p), orient(r, s, q));
    let (d3, d4) = (orient(p, q, r), orient(p, q, s));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    // Collinear overlap (or touching in an interior point).
    let on = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        orient(a, b, c) == 0.0
            && c[0] >= a[0].min(b[0])
            && c[0] <= a[0].max(b[0])
            && c[1] >= a[1].min(b[1])
            && c[1] <= a[1].max(b[1])
    };
    (on(r, s, p) && !shared(p))
        || (on(r, s, q) && !shared(q))
        || (on(p, q, r) && !(r == p || r == q))
        || (on(p, q, s) && !(s == p || s == q))
}

/// The constrained Delaunay triangulation of `points` (`(P, 2)`), in which every constraint
/// `[i, j]` (an index pair) appears as an edge. A constraint that passes exactly through another
/// point is split there (both halves appear). Returns `(T, 3)` point indices, each triangle
/// positively oriented (see the module docs); every point is a corner of some triangle.
pub fn triangulate(points: &[[f64; 2]], constraints: &[[u32; 2]]) -> Result<Vec<[u32; 3]>> {
    if points.len() < 3 {
        return Err(CoreError::value(
            "points",
            format!("need at least 3 points, got {}", points.len()),
        ));
    }
    if points.len() > u32::MAX as usize {
        return Err(CoreError::value("points", "too many points"));
    }
    check_finite_f64("points", points.as_flattened())?;
    // spade allocates as it goes and aborts when it cannot: check first that its peak is there.
    mem::probe("points", "the triangulation", points.len(), SPADE_BYTES_PER_POINT)?;
    check_duplicates(points)?;
    check_indices("constraints", constraints.as_flattened(), points.len(), "points")?;
    if let Some((k, c)) = constraints.iter().enumerate().find(|(_, c)| c[0] == c[1]) {
        return Err(CoreError::value(
            "constraints",
            format!("constraint {k} joins point {} to itself", c[0]),
        ));
    }

    let vertices: Vec<Vertex> = mem::collect(
        "points",
        "the triangulation",
        points.len(),
        points.iter().enumerate().map(|(i, p)| Vertex {
            pos: Point2::new(p[0], p[1]),
            index: i as u32,
        }),
    )?;
    let mut cdt: ConstrainedDelaunayTriangulation<Vertex> =
        ConstrainedDelaunayTriangulation::bulk_load(vertices).map_err(insertion_error)?;
    if cdt.num_vertices() != points.len() {
        // Duplicates were rejected above; spade would only merge points it considers equal.
        return Err(CoreError::value("points", "some points coincide"));
    }
    if cdt.num_inner_faces() == 0 {
        return Err(CoreError::value(
            "points",
            "all points lie on one line; there is no triangle",
        ));
    }
    let mut handle = mem::filled(
        "points",
        "the triangulation",
        points.len(),
        None::<FixedVertexHandle>,
    )?;
    for v in cdt.vertices() {
        handle[v.data().index as usize] = Some(v.fix());
    }
    if handle.iter().any(Option::is_none) {
        return Err(CoreError::value(
            "points",
            "a point was lost by the triangulation",
        ));
    }

    for (k, c) in constraints.iter().enumerate() {
        let (Some(from), Some(to)) = (handle[c[0] as usize], handle[c[1] as usize]) else {
            return Err(CoreError::value(
                "points",
                "a point was lost by the triangulation",
            ));
        };
        if !cdt.can_add_constraint(from, to) {
            let (p, q) = (points[c[0] as usize], points[c[1] as usize]);
            let other = constraints[..k]
                .iter()
                .position(|e| segments_cross(p, q, points[e[0] as usize], points[e[1] as usize]));
            let with = match other {
                Some(j) => format!("constraint {j} ({}, {})", constraints[j][0], constraints[j][1]),
                None => "an earlier constraint".to_string(),
            };
            return Err(CoreError::value(
                "constraints",
                format!("constraint {k} ({}, {}) crosses {with}", c[0], c[1]),
            ));
        }
        // Non-panicking; it changes nothing if it finds a conflict (checked just above).
        cdt.try_add_constraint(from, to);
    }

    let tris = mem::collect(
        "points",
        "the triangles",
        cdt.num_inner_faces(),
        cdt.inner_faces().map(|f| {
            let v = f.vertices().map(|v| v.data().index);
            let p = v.map(|i| points[i as usize]);
            // spade's faces are counter-clockwise; keep that promise even for slivers whose
            // floating-point area disagrees with spade's exact predicate.
            if orient(p[0], p[1], p[2]) < 0.0 {
                [v[0], v[2], v[1]]
            } else {
                v
            }
        }),
    )?;
    Ok(tris)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashSet;

    fn edges(tris: &[[u32; 3]]) -> HashSet<(u32, u32)> {
        tris.iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect()
    }

    #[test]
    fn square_gives_two_positive_triangles() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let tris = triangulate(&pts, &[]).unwrap();
        assert_eq!(tris.len(), 2);
        for t in &tris {
            assert!(orient(pts[t[0] as usize], pts[t[1] as usize], pts[t[2] as usize]) > 0.0);
        }
    }

    #[test]
    fn constraints_appear_as_edges() {
        // A long thin diamond: Delaunay joins the short diagonal; the constraint forces the long.
        let pts = [[0.0, 0.0], [10.0, -1.0], [20.0, 0.0], [10.0, 1.0]];
        let free = triangulate(&pts, &[]).unwrap();
        assert!(edges(&free).contains(&(1, 3)));
        let forced = triangulate(&pts, &[[0, 2]]).unwrap();
        assert!(edges(&forced).contains(&(0, 2)));
        assert!(!edges(&forced).contains(&(1, 3)));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let msg = |r: Result<Vec<[u32; 3]>>| match r {
            Err(e) => e.to_string(),
            Ok(t) => panic!("expected an error, got {t:?}"),
        };
        assert!(msg(triangulate(&[[0.0, 0.0], [1.0, 0.0]], &[])).contains("at least 3"));
        assert!(
            msg(triangulate(
                &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]],
                &[]
            ))
            .contains("one line")
        );
        let m = msg(triangulate(
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]],
            &[],
        ));
        assert!(m.contains("points 1 and 3"), "{m}");
        assert!(msg(triangulate(&[[0.0, f64::NAN], [1.0, 0.0], [0.0, 1.0]], &[])).contains("not finite"));
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(msg(triangulate(&sq, &[[0, 4]])).contains("constraints"));
        assert!(msg(triangulate(&sq, &[[2, 2]])).contains("itself"));
        let m = msg(triangulate(&sq, &[[0, 2], [1, 3]]));
        assert!(
            m.contains("constraint 1 (1, 3) crosses constraint 0 (0, 2)"),
            "{m}"
        );
        assert!(msg(triangulate(&[[0.0, 0.0], [1e300, 0.0], [0.0, 1.0]], &[])).contains("too large"));
    }

    proptest! {
        /// Random points: all used, positively oriented, and empty circumcircles (Delaunay).
        #[test]
        fn random_points_are_delaunay(coords in proptest::collection::vec(0.0f64..100.0, 6..80)) {
            let pts: Vec<[f64; 2]> = coords.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            let Ok(tris) = triangulate(&pts, &[]) else { return Ok(()) }; // duplicates/collinear
            let used: HashSet<u32> = tris.iter().flatten().copied().collect();
            prop_assert_eq!(used.len(), pts.len());
            for t in &tris {
                let [a, b, c] = t.map(|i| pts[i as usize]);
                prop_assert!(orient(a, b, c) > 0.0);
                for (i, d) in pts.iter().enumerate() {
                    if t.contains(&(i as u32)) { continue; }
                    // In-circle determinant, positive when d is strictly inside (a, b, c ccw).
                    let m = |p: [f64; 2]| [p[0] - d[0], p[1] - d[1], (p[0] - d[0]).powi(2) + (p[1] - d[1]).powi(2)];
                    let (ra, rb, rc) = (m(a), m(b), m(c));
                    let det = ra[0] * (rb[1] * rc[2] - rb[2] * rc[1]) - ra[1] * (rb[0] * rc[2] - rb[2] * rc[0])
                        + ra[2] * (rb[0] * rc[1] - rb[1] * rc[0]);
                    prop_assert!(det <= 1e-6 * (1.0 + ra[2] + rb[2] + rc[2]).powi(2), "point {} inside circle of {:?}", i, t);
                }
            }
        }
    }
}
