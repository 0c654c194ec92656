//! The SPL field (see `../shared/reference/spl-field-and-nao.md`): lines, centre
//! circle, penalty and goal areas, penalty marks, goals. Point-symmetric.

/// Field dimensions, metres (SPL indoor field).
pub mod dims {
    pub const HALF_LENGTH: f64 = 4.5;
    pub const HALF_WIDTH: f64 = 3.0;
    pub const LINE_WIDTH: f64 = 0.05;
    pub const CARPET_HALF_LENGTH: f64 = 5.2;
    pub const CARPET_HALF_WIDTH: f64 = 3.7;
    pub const CENTRE_CIRCLE_RADIUS: f64 = 0.75;
    pub const PENALTY_AREA_X: f64 = 2.85;
    pub const PENALTY_AREA_HALF_WIDTH: f64 = 2.0;
    pub const GOAL_AREA_X: f64 = 3.9;
    pub const GOAL_AREA_HALF_WIDTH: f64 = 1.1;
    pub const PENALTY_MARK_X: f64 = 3.2;
    pub const PENALTY_MARK_SIZE: f64 = 0.1;
    pub const GOAL_POST_X: f64 = 4.525;
    pub const GOAL_POST_Y: f64 = 0.8;
    pub const GOAL_POST_RADIUS: f64 = 0.05;
    pub const GOAL_HEIGHT: f64 = 0.85;
}

use dims::*;

/// What lies on the floor at a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Floor {
    Line,
    Carpet,
    Beyond,
}

fn on_segment_x(x: f64, y: f64, x0: f64, y_lo: f64, y_hi: f64) -> bool {
    (x - x0).abs() <= LINE_WIDTH / 2.0 && y >= y_lo - LINE_WIDTH / 2.0 && y <= y_hi + LINE_WIDTH / 2.0
}

fn on_segment_y(x: f64, y: f64, y0: f64, x_lo: f64, x_hi: f64) -> bool {
    (y - y0).abs() <= LINE_WIDTH / 2.0 && x >= x_lo - LINE_WIDTH / 2.0 && x <= x_hi + LINE_WIDTH / 2.0
}

/// The floor at a field point.
pub fn floor_at(x: f64, y: f64) -> Floor {
    if x.abs() > CARPET_HALF_LENGTH || y.abs() > CARPET_HALF_WIDTH {
        return Floor::Beyond;
    }
    // Point symmetry: fold onto the +x half for the half-specific markings.
    let (fx, fy) = if x < 0.0 { (-x, -y) } else { (x, y) };
    let line = on_segment_y(x, y, HALF_WIDTH, -HALF_LENGTH, HALF_LENGTH)
        || on_segment_y(x, y, -HALF_WIDTH, -HALF_LENGTH, HALF_LENGTH)
        || on_segment_x(x, y, 0.0, -HALF_WIDTH, HALF_WIDTH)
        || on_segment_x(fx, fy, HALF_LENGTH, -HALF_WIDTH, HALF_WIDTH)
        || on_segment_x(
            fx,
            fy,
            PENALTY_AREA_X,
            -PENALTY_AREA_HALF_WIDTH,
            PENALTY_AREA_HALF_WIDTH,
        )
        || on_segment_y(fx, fy, PENALTY_AREA_HALF_WIDTH, PENALTY_AREA_X, HALF_LENGTH)
        || on_segment_y(fx, fy, -PENALTY_AREA_HALF_WIDTH, PENALTY_AREA_X, HALF_LENGTH)
        || on_segment_x(fx, fy, GOAL_AREA_X, -GOAL_AREA_HALF_WIDTH, GOAL_AREA_HALF_WIDTH)
        || on_segment_y(fx, fy, GOAL_AREA_HALF_WIDTH, GOAL_AREA_X, HALF_LENGTH)
        || on_segment_y(fx, fy, -GOAL_AREA_HALF_WIDTH, GOAL_AREA_X, HALF_LENGTH)
        || ((x * x + y * y).sqrt() - CENTRE_CIRCLE_RADIUS).abs() <= LINE_WIDTH / 2.0
        || ((fx - PENALTY_MARK_X).abs() <= PENALTY_MARK_SIZE / 2.0 && fy.abs() <= PENALTY_MARK_SIZE / 2.0);
    if line {
        Floor::Line
    } else {
        Floor::Carpet
    }
}

/// [`floor_at`] on a 1 cm raster for the ray caster (one lookup per ray): one
/// bit per cell, in blocks of 8 x 8 cells per `u64`, so that the cells a camera row
/// sweeps over stay in the cache (a byte per cell did not, and cost more than the
/// rest of the ray).
pub struct FloorMap {
    blocks: Vec<u64>,
    /// How many blocks with a line lie below and left of each block corner
    /// (`(BLOCK_ROWS + 1) x (BLOCK_COLUMNS + 1)`), for [`Self::is_carpet_only`].
    line_blocks_below: Vec<u32>,
}

impl std::fmt::Debug for FloorMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FloorMap({}x{} cells)", Self::COLUMNS, Self::ROWS)
    }
}

impl FloorMap {
    const CELL: f64 = 0.01;
    const PER_METRE: f64 = 100.0;
    const COLUMNS: usize = (2.0 * CARPET_HALF_LENGTH / Self::CELL + 0.5) as usize;
    const ROWS: usize = (2.0 * CARPET_HALF_WIDTH / Self::CELL + 0.5) as usize;
    const BLOCK_COLUMNS: usize = Self::COLUMNS.div_ceil(8);
    const BLOCK_ROWS: usize = Self::ROWS.div_ceil(8);

    /// The raster, built once.
    pub fn shared() -> &'static Self {
        static MAP: std::sync::OnceLock<FloorMap> = std::sync::OnceLock::new();
        MAP.get_or_init(|| {
            let mut blocks = vec![0u64; Self::BLOCK_COLUMNS * Self::BLOCK_ROWS];
            for r in 0..Self::ROWS {
                let y = -CARPET_HALF_WIDTH + (r as f64 + 0.5) * Self::CELL;
                for c in 0..Self::COLUMNS {
                    let x = -CARPET_HALF_LENGTH + (c as f64 + 0.5) * Self::CELL;
                    if floor_at(x, y) == Floor::Line {
                        blocks[(r / 8) * Self::BLOCK_COLUMNS + c / 8] |= 1 << ((r % 8) * 8 + c % 8);
                    }
                }
            }
            let stride = Self::BLOCK_COLUMNS + 1;
            let mut line_blocks_below = vec![0u32; stride * (Self::BLOCK_ROWS + 1)];
            for br in 0..Self::BLOCK_ROWS {
                for bc in 0..Self::BLOCK_COLUMNS {
                    line_blocks_below[(br + 1) * stride + bc + 1] =
                        u32::from(blocks[br * Self::BLOCK_COLUMNS + bc] != 0)
                            + line_blocks_below[br * stride + bc + 1]
                            + line_blocks_below[(br + 1) * stride + bc]
                            - line_blocks_below[br * stride + bc];
                }
            }
            Self {
                blocks,
                line_blocks_below,
            }
        })
    }

    /// Whether no line lies in any cell that [`Self::is_line_inside`] gives for a
    /// point of the rectangle `[x0, y0, x1, y1]`, which must lie inside
    /// [`Self::INNER`] give or take a centimetre, so that its cells lie on the
    /// carpet (decided by whole blocks of 8 x 8 cells: `false` may be said of a
    /// rectangle without a line, never `true` of one with a line).
    #[inline(always)]
    pub fn is_carpet_only(&self, [x0, y0, x1, y1]: [f64; 4]) -> bool {
        // The cells of the corners, as `is_line_inside` computes them: it rounds
        // monotonically, so every point between has its cell between.
        let cell = |v: f64, half: f64| ((v + half) * Self::PER_METRE) as u32 as usize / 8;
        let (c0, c1) = (cell(x0, CARPET_HALF_LENGTH), cell(x1, CARPET_HALF_LENGTH) + 1);
        let (r0, r1) = (cell(y0, CARPET_HALF_WIDTH), cell(y1, CARPET_HALF_WIDTH) + 1);
        let stride = Self::BLOCK_COLUMNS + 1;
        let at = |r: usize, c: usize| self.line_blocks_below[r * stride + c];
        at(r1, c1) + at(r0, c0) == at(r0, c1) + at(r1, c0)
    }

    /// Whether a point of the carpet at least [`Self::INNER_MARGIN`] inside its
    /// edge is on a line: [`Self::get`] without the edge checks, the same answer.
    #[inline(always)]
    pub fn is_line_inside(&self, x: f64, y: f64) -> bool {
        // In (0, COLUMNS − 1) and (0, ROWS − 1): no clamping needed.
        let c = ((x + CARPET_HALF_LENGTH) * Self::PER_METRE) as u32 as usize;
        let r = ((y + CARPET_HALF_WIDTH) * Self::PER_METRE) as u32 as usize;
        let block = self.blocks[(r / 8) * Self::BLOCK_COLUMNS + c / 8];
        block >> ((r % 8) * 8 + c % 8) & 1 != 0
    }

    /// How far inside the carpet's edge [`Self::is_line_inside`] may be asked, metres.
    pub const INNER_MARGIN: f64 = 0.02;

    /// The carpet shrunk by [`Self::INNER_MARGIN`]: `[x0, y0, x1, y1]`.
    pub const INNER: [f64; 4] = [
        -CARPET_HALF_LENGTH + Self::INNER_MARGIN,
        -CARPET_HALF_WIDTH + Self::INNER_MARGIN,
        CARPET_HALF_LENGTH - Self::INNER_MARGIN,
        CARPET_HALF_WIDTH - Self::INNER_MARGIN,
    ];

    /// The floor at a field point (to the nearest centimetre).
    #[inline]
    pub fn get(&self, x: f64, y: f64) -> Floor {
        if x.abs() >= CARPET_HALF_LENGTH || y.abs() >= CARPET_HALF_WIDTH {
            return Floor::Beyond;
        }
        // Through u32, which saturates like a cast to usize in fewer
        // instructions: the same cell.
        let c = (((x + CARPET_HALF_LENGTH) * Self::PER_METRE) as u32 as usize).min(Self::COLUMNS - 1);
        let r = (((y + CARPET_HALF_WIDTH) * Self::PER_METRE) as u32 as usize).min(Self::ROWS - 1);
        let block = self.blocks[(r / 8) * Self::BLOCK_COLUMNS + c / 8];
        if block >> ((r % 8) * 8 + c % 8) & 1 != 0 {
            Floor::Line
        } else {
            Floor::Carpet
        }
    }
}

/// Goal posts as (x, y) of their axes.
pub const GOAL_POSTS: [(f64, f64); 4] = [
    (GOAL_POST_X, GOAL_POST_Y),
    (GOAL_POST_X, -GOAL_POST_Y),
    (-GOAL_POST_X, GOAL_POST_Y),
    (-GOAL_POST_X, -GOAL_POST_Y),
];

/// The line segments of the field, for percepts: (x0, y0, x1, y1).
pub fn line_segments() -> Vec<[f64; 4]> {
    let mut s = vec![
        [-HALF_LENGTH, HALF_WIDTH, HALF_LENGTH, HALF_WIDTH],
        [-HALF_LENGTH, -HALF_WIDTH, HALF_LENGTH, -HALF_WIDTH],
        [0.0, -HALF_WIDTH, 0.0, HALF_WIDTH],
    ];
    for sign in [1.0, -1.0] {
        let half = [
            [HALF_LENGTH, -HALF_WIDTH, HALF_LENGTH, HALF_WIDTH],
            [
                PENALTY_AREA_X,
                -PENALTY_AREA_HALF_WIDTH,
                PENALTY_AREA_X,
                PENALTY_AREA_HALF_WIDTH,
            ],
            [
                PENALTY_AREA_X,
                PENALTY_AREA_HALF_WIDTH,
                HALF_LENGTH,
                PENALTY_AREA_HALF_WIDTH,
            ],
            [
                PENALTY_AREA_X,
                -PENALTY_AREA_HALF_WIDTH,
                HALF_LENGTH,
                -PENALTY_AREA_HALF_WIDTH,
            ],
            [
                GOAL_AREA_X,
                -GOAL_AREA_HALF_WIDTH,
                GOAL_AREA_X,
                GOAL_AREA_HALF_WIDTH,
            ],
            [
                GOAL_AREA_X,
                GOAL_AREA_HALF_WIDTH,
                HALF_LENGTH,
                GOAL_AREA_HALF_WIDTH,
            ],
            [
                GOAL_AREA_X,
                -GOAL_AREA_HALF_WIDTH,
                HALF_LENGTH,
                -GOAL_AREA_HALF_WIDTH,
            ],
        ];
        for l in half {
            s.push([sign * l[0], sign * l[1], sign * l[2], sign * l[3]]);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn a_rectangle_said_to_be_carpet_only_has_no_line_cell(
            x in FloorMap::INNER[0]..FloorMap::INNER[2],
            y in FloorMap::INNER[1]..FloorMap::INNER[3],
            w in 0.0f64..0.6,
            h in 0.0f64..0.6,
        ) {
            let map = FloorMap::shared();
            let [x1, y1] = [(x + w).min(FloorMap::INNER[2] - 1e-9), (y + h).min(FloorMap::INNER[3] - 1e-9)];
            if map.is_carpet_only([x, y, x1, y1]) {
                // Every cell the rectangle touches, by points 4 mm apart and its edges.
                let steps = |a: f64, b: f64| {
                    let n = ((b - a) / 0.004).ceil() as usize + 1;
                    (0..=n).map(move |i| (a + (b - a) * i as f64 / n as f64).min(b))
                };
                for px in steps(x, x1) {
                    for py in steps(y, y1) {
                        prop_assert!(!map.is_line_inside(px, py), "line at ({px}, {py})");
                    }
                }
            }
        }
    }

    #[test]
    fn carpet_only_is_said_of_open_carpet_and_not_across_a_line() {
        let map = FloorMap::shared();
        assert!(map.is_carpet_only([1.0, 1.0, 1.3, 1.2]));
        assert!(!map.is_carpet_only([-0.1, 1.0, 0.1, 1.2]), "the halfway line");
        assert!(!map.is_carpet_only([0.7, -0.05, 0.8, 0.05]), "the centre circle");
    }

    #[test]
    fn the_markings_are_where_the_rules_put_them() {
        assert_eq!(floor_at(0.3, 0.3), Floor::Carpet);
        assert_eq!(
            floor_at(0.0, 0.0),
            Floor::Line,
            "the centre spot lies on the halfway line"
        );
        assert_eq!(floor_at(0.75, 0.0), Floor::Line);
        assert_eq!(floor_at(0.0, 1.5), Floor::Line, "halfway line");
        assert_eq!(floor_at(4.5, 1.0), Floor::Line, "goal line");
        assert_eq!(floor_at(3.2, 0.0), Floor::Line, "penalty mark");
        assert_eq!(floor_at(2.85, 1.9), Floor::Line, "penalty area");
        assert_eq!(floor_at(2.0, 2.5), Floor::Carpet);
        assert_eq!(floor_at(5.0, 3.5), Floor::Carpet, "border");
        assert_eq!(floor_at(5.3, 0.0), Floor::Beyond);
    }

    #[test]
    fn the_floor_raster_agrees_with_the_exact_floor_away_from_edges() {
        let map = FloorMap::shared();
        let mut differ = 0;
        let mut n = 0;
        for i in -150..150 {
            for j in -100..100 {
                let (x, y) = (f64::from(i) * 0.0347, f64::from(j) * 0.0367);
                n += 1;
                differ += usize::from(map.get(x, y) != floor_at(x, y));
            }
        }
        // Only points within half a centimetre of a line's edge can differ.
        assert!(differ * 200 < n, "{differ} of {n} differ");
        assert_eq!(map.get(0.0, 1.5), Floor::Line);
        assert_eq!(map.get(5.3, 0.0), Floor::Beyond);
    }

    #[test]
    fn the_field_is_point_symmetric() {
        let mut k = 0u32;
        for i in -60..=60 {
            for j in -45..=45 {
                let (x, y) = (f64::from(i) * 0.087, f64::from(j) * 0.083);
                assert_eq!(floor_at(x, y), floor_at(-x, -y), "at {x}, {y}");
                k += 1;
            }
        }
        assert!(k > 10_000);
        let segs = line_segments();
        for s in &segs {
            let m = [-s[0], -s[1], -s[2], -s[3]];
            let mr = [m[2], m[3], m[0], m[1]];
            let same = |a: &[f64; 4], b: &[f64; 4]| (0..4).all(|i| (a[i] - b[i]).abs() < 1e-12);
            assert!(
                segs.iter().any(|t| same(t, &m) || same(t, &mr)),
                "{s:?} has no mirror image"
            );
        }
    }
}
