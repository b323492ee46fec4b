//! The rollouts table: [`Row`], one rollout's outcome, and the one column table ([`Col`], in the order of
//! [`table`]) that drives the writer of `rollouts.csv`, the writer of `rollouts.npy` and the reader of the CSV
//! (resumed batches, merged shards).

use std::path::Path;

use anyhow::{bail, Context};

use super::study::{Disturbance, ForcePoint, Rollout, Study};
use crate::model::Model;

/// One rollout's outcome: the row of `rollouts.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub disturbance: usize,
    pub inverse: String,
    /// The strategy's name (its inverse's in a study of `inverses`).
    pub strategy: String,
    pub optimised: bool,
    pub link: usize,
    pub dist: f64,
    pub fx: f64,
    pub fy: f64,
    /// Spatial arms: F₀'s z, the point in its link's frame, F₀'s elevation (the azimuth is `direction_deg`).
    pub fz: f64,
    pub point: [f64; 3],
    pub magnitude: f64,
    pub direction_deg: f64,
    pub elevation_deg: f64,
    pub onset: f64,
    pub off: f64,
    pub q0: Vec<f64>,
    pub max_e: f64,
    pub t_max_e: f64,
    pub rms_e: f64,
    pub final_e: f64,
    /// ‖e‖ and s at the force's onset, the k_g step, the force's end and the end.
    pub e_at: [f64; 4],
    pub s_at: [f64; 4],
    pub diverged: bool,
    pub diverged_t: f64,
    pub reason: String,
    /// Spatial arms: the first joint (from 1) outside its limits, 0 for none, and when (NaN for none).
    pub limit_joint: usize,
    pub limit_t: f64,
}

impl Row {
    /// A row of an n-link arm with every field unset (NaN, 0, empty).
    fn blank(n: usize) -> Row {
        Row {
            index: 0,
            disturbance: 0,
            inverse: String::new(),
            strategy: String::new(),
            optimised: false,
            link: 0,
            dist: f64::NAN,
            fx: f64::NAN,
            fy: f64::NAN,
            fz: f64::NAN,
            point: [f64::NAN; 3],
            magnitude: f64::NAN,
            direction_deg: f64::NAN,
            elevation_deg: f64::NAN,
            onset: f64::NAN,
            off: f64::NAN,
            q0: vec![f64::NAN; n],
            max_e: f64::NAN,
            t_max_e: f64::NAN,
            rms_e: f64::NAN,
            final_e: f64::NAN,
            e_at: [f64::NAN; 4],
            s_at: [f64::NAN; 4],
            diverged: false,
            diverged_t: f64::NAN,
            reason: String::new(),
            limit_joint: 0,
            limit_t: f64::NAN,
        }
    }

    /// The row of a rollout of disturbance `d` before it has run (its outcome NaN).
    pub fn base(study: &Study, d: &Disturbance, rollout: Rollout) -> Row {
        let Rollout {
            index,
            strategy: st,
            optimised,
        } = rollout;
        let strategy = &study.strategies[st];
        Row {
            index,
            disturbance: d.k,
            inverse: strategy.inverse.as_str().into(),
            strategy: strategy.name.clone(),
            optimised,
            link: d.at.link() + 1,
            dist: d.at.dist(),
            fx: d.force[0],
            fy: d.force[1],
            fz: d.force[2],
            point: match d.at {
                ForcePoint::Spatial { point, .. } => point.offset,
                ForcePoint::Planar(_) => [f64::NAN; 3],
            },
            magnitude: d.magnitude,
            direction_deg: d.direction_deg,
            elevation_deg: d.elevation_deg,
            onset: d.onset,
            off: d.off.unwrap_or(f64::NAN),
            q0: d.q0.clone(),
            ..Row::blank(0)
        }
    }

    /// Distance of A_F from the base along the arm (m).
    pub fn arc(&self, model: &Model) -> f64 {
        model.links[..self.link - 1]
            .iter()
            .map(|l| l.length)
            .sum::<f64>()
            + self.dist
    }
}

/// One column of the rollouts table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Col {
    Index,
    Disturbance,
    Inverse,
    Strategy,
    Optimised,
    Link,
    Dist,
    Fx,
    Fy,
    Fz,
    /// Coordinate i of the point in its link's frame (spatial).
    Point(usize),
    Magnitude,
    DirectionDeg,
    AzimuthDeg,
    ElevationDeg,
    Onset,
    Off,
    /// q0 of joint i (from 0).
    Q0(usize),
    MaxE,
    TMaxE,
    RmsE,
    FinalE,
    /// ‖e‖ and s at instant j of [`AT`].
    EAt(usize),
    SAt(usize),
    Diverged,
    DivergedT,
    Reason,
    LimitJoint,
    LimitT,
}

/// The shape of a study's table: the arm's joints and its family (a spatial arm's table has the 3-D force, the
/// point in its link's frame, the direction as azimuth and elevation, and the joint-limit flag).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Table {
    pub n: usize,
    pub spatial: bool,
}

impl Table {
    /// A planar arm's table.
    pub fn planar(n: usize) -> Table {
        Table { n, spatial: false }
    }
}

impl Study {
    /// The shape of the study's table.
    pub fn table(&self) -> Table {
        Table {
            n: self.n(),
            spatial: self.is_spatial(),
        }
    }
}

/// The instants of `Row::e_at` and `Row::s_at`, as the column names spell them.
pub const AT: [&str; 4] = ["onset", "kg", "off", "end"];

/// The columns of a table, in order.
pub fn table(t: Table) -> Vec<Col> {
    use Col::*;
    let mut c = vec![Index, Disturbance, Inverse, Strategy, Optimised, Link, Dist];
    if t.spatial {
        c.extend([
            Point(0),
            Point(1),
            Point(2),
            Fx,
            Fy,
            Fz,
            Magnitude,
            AzimuthDeg,
            ElevationDeg,
        ]);
    } else {
        c.extend([Fx, Fy, Magnitude, DirectionDeg]);
    }
    c.extend([Onset, Off]);
    c.extend((0..t.n).map(Q0));
    c.extend([MaxE, TMaxE, RmsE, FinalE]);
    c.extend((0..AT.len()).map(EAt));
    c.extend((0..AT.len()).map(SAt));
    c.extend([Diverged, DivergedT, Reason]);
    if t.spatial {
        c.extend([LimitJoint, LimitT]);
    }
    c
}

/// A cell's value, typed as the CSV writes it.
enum Cell<'a> {
    Int(usize),
    Flag(bool),
    Num(f64),
    /// The inverse's name (0 pinv, 1 dyn in the `.npy`).
    Inverse(&'a str),
    /// Free text (commas become semicolons in the CSV; not in the `.npy`).
    Text(&'a str),
}

impl Cell<'_> {
    fn csv(&self) -> String {
        match *self {
            Cell::Int(v) => v.to_string(),
            Cell::Flag(b) => (b as u8).to_string(),
            Cell::Num(v) => format!("{v}"),
            Cell::Inverse(s) => s.to_string(),
            Cell::Text(s) => s.replace(',', ";"),
        }
    }

    fn npy(&self) -> Option<f64> {
        match *self {
            Cell::Int(v) => Some(v as f64),
            Cell::Flag(b) => Some(b as u8 as f64),
            Cell::Num(v) => Some(v),
            Cell::Inverse(s) => Some(if s == "dyn" { 1.0 } else { 0.0 }),
            Cell::Text(_) => None,
        }
    }
}

impl Col {
    pub fn name(self) -> String {
        use Col::*;
        match self {
            Index => "index".into(),
            Disturbance => "disturbance".into(),
            Inverse => "inverse".into(),
            Strategy => "strategy".into(),
            Optimised => "optimised".into(),
            Link => "link".into(),
            Dist => "dist".into(),
            Fx => "fx".into(),
            Fy => "fy".into(),
            Fz => "fz".into(),
            Point(i) => ["px", "py", "pz"][i].into(),
            Magnitude => "magnitude".into(),
            DirectionDeg => "direction_deg".into(),
            AzimuthDeg => "azimuth_deg".into(),
            ElevationDeg => "elevation_deg".into(),
            Onset => "onset".into(),
            Off => "off".into(),
            Q0(i) => format!("q0_{}", i + 1),
            MaxE => "max_e".into(),
            TMaxE => "t_max_e".into(),
            RmsE => "rms_e".into(),
            FinalE => "final_e".into(),
            EAt(j) => format!("e_{}", AT[j]),
            SAt(j) => format!("s_{}", AT[j]),
            Diverged => "diverged".into(),
            DivergedT => "diverged_t".into(),
            Reason => "reason".into(),
            LimitJoint => "limit_joint".into(),
            LimitT => "limit_t".into(),
        }
    }

    fn get(self, r: &Row) -> Cell<'_> {
        use Col::*;
        match self {
            Index => Cell::Int(r.index),
            Disturbance => Cell::Int(r.disturbance),
            Inverse => Cell::Inverse(&r.inverse),
            Strategy => Cell::Text(&r.strategy),
            Optimised => Cell::Flag(r.optimised),
            Link => Cell::Int(r.link),
            LimitJoint => Cell::Int(r.limit_joint),
            Diverged => Cell::Flag(r.diverged),
            Reason => Cell::Text(&r.reason),
            _ => Cell::Num(self.num(r)),
        }
    }

    /// The value of a number column.
    fn num(self, r: &Row) -> f64 {
        use Col::*;
        match self {
            Dist => r.dist,
            Fx => r.fx,
            Fy => r.fy,
            Fz => r.fz,
            Point(i) => r.point[i],
            Magnitude => r.magnitude,
            DirectionDeg | AzimuthDeg => r.direction_deg,
            ElevationDeg => r.elevation_deg,
            Onset => r.onset,
            Off => r.off,
            Q0(i) => r.q0[i],
            MaxE => r.max_e,
            TMaxE => r.t_max_e,
            RmsE => r.rms_e,
            FinalE => r.final_e,
            EAt(j) => r.e_at[j],
            SAt(j) => r.s_at[j],
            DivergedT => r.diverged_t,
            LimitT => r.limit_t,
            Index | Disturbance | Inverse | Strategy | Optimised | Link | LimitJoint | Diverged
            | Reason => {
                unreachable!("{self:?} is not a number column")
            }
        }
    }

    /// The field of a number column, to set.
    fn num_mut(self, r: &mut Row) -> &mut f64 {
        use Col::*;
        match self {
            Dist => &mut r.dist,
            Fx => &mut r.fx,
            Fy => &mut r.fy,
            Fz => &mut r.fz,
            Point(i) => &mut r.point[i],
            Magnitude => &mut r.magnitude,
            DirectionDeg | AzimuthDeg => &mut r.direction_deg,
            ElevationDeg => &mut r.elevation_deg,
            Onset => &mut r.onset,
            Off => &mut r.off,
            Q0(i) => &mut r.q0[i],
            MaxE => &mut r.max_e,
            TMaxE => &mut r.t_max_e,
            RmsE => &mut r.rms_e,
            FinalE => &mut r.final_e,
            EAt(j) => &mut r.e_at[j],
            SAt(j) => &mut r.s_at[j],
            DivergedT => &mut r.diverged_t,
            LimitT => &mut r.limit_t,
            Index | Disturbance | Inverse | Strategy | Optimised | Link | LimitJoint | Diverged
            | Reason => {
                unreachable!("{self:?} is not a number column")
            }
        }
    }

    /// Sets this column of `r` from its CSV text.
    fn set(self, r: &mut Row, text: &str) -> anyhow::Result<()> {
        use Col::*;
        match self {
            Index => r.index = text.parse()?,
            Disturbance => r.disturbance = text.parse()?,
            Inverse => r.inverse = text.to_string(),
            Strategy => r.strategy = text.to_string(),
            Optimised => r.optimised = text == "1",
            Link => r.link = text.parse()?,
            LimitJoint => r.limit_joint = text.parse()?,
            Diverged => r.diverged = text == "1",
            Reason => r.reason = text.to_string(),
            _ => *self.num_mut(r) = text.parse()?,
        }
        Ok(())
    }
}

/// The values of one column of the table, typed as the CSV writes them.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// `index`, `disturbance`, `link`.
    Ints(Vec<usize>),
    /// `optimised`, `diverged` (1/0 in the CSV).
    Flags(Vec<bool>),
    Numbers(Vec<f64>),
    /// `inverse`, `strategy` and `reason` (the CSV writes commas of a reason as semicolons; these are the texts as they are).
    Texts(Vec<String>),
}

/// The table of `rows` column by column, named and ordered as `rollouts.csv`'s header: for
/// callers that hand the rows on as arrays (the Python module).
pub fn column_values(rows: &[Row], t: Table) -> Vec<(String, Column)> {
    table(t)
        .into_iter()
        .map(|c| {
            let values = match c {
                Col::Index | Col::Disturbance | Col::Link | Col::LimitJoint => Column::Ints(
                    rows.iter()
                        .map(|r| match c.get(r) {
                            Cell::Int(v) => v,
                            _ => unreachable!("an int column"),
                        })
                        .collect(),
                ),
                Col::Optimised | Col::Diverged => Column::Flags(
                    rows.iter()
                        .map(|r| matches!(c.get(r), Cell::Flag(true)))
                        .collect(),
                ),
                Col::Inverse => Column::Texts(rows.iter().map(|r| r.inverse.clone()).collect()),
                Col::Strategy => Column::Texts(rows.iter().map(|r| r.strategy.clone()).collect()),
                Col::Reason => Column::Texts(rows.iter().map(|r| r.reason.clone()).collect()),
                _ => Column::Numbers(rows.iter().map(|r| c.num(r)).collect()),
            };
            (c.name(), values)
        })
        .collect()
}

/// Column names of `rollouts.csv`.
pub fn columns(t: Table) -> Vec<String> {
    table(t).into_iter().map(Col::name).collect()
}

fn csv_line(cols: &[Col], r: &Row) -> String {
    cols.iter()
        .map(|c| c.get(r).csv())
        .collect::<Vec<_>>()
        .join(",")
}

fn parse_line(cols: &[Col], line: &str, n: usize) -> anyhow::Result<Row> {
    // n: the joints of q0
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != cols.len() {
        bail!("{} fields, {} expected", f.len(), cols.len());
    }
    let mut r = Row::blank(n);
    for (i, (c, text)) in cols.iter().zip(&f).enumerate() {
        c.set(&mut r, text)
            .with_context(|| format!("field {i}: {text:?}"))?;
    }
    Ok(r)
}

/// The CSV text of rows (with its header).
pub fn rows_csv(rows: &[Row], t: Table) -> String {
    let cols = table(t);
    let mut s = columns(t).join(",");
    s.push('\n');
    for r in rows {
        s += &csv_line(&cols, r);
        s.push('\n');
    }
    s
}

/// Reads a CSV written by [`rows_csv`].
pub fn read_rows(path: &Path, t: Table) -> anyhow::Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    if header != columns(t).join(",") {
        bail!(
            "{}: not a rollouts table of this study (its header differs)",
            path.display()
        );
    }
    let cols = table(t);
    lines
        .enumerate()
        .map(|(i, l)| {
            parse_line(&cols, l, t.n).with_context(|| format!("{} line {}", path.display(), i + 2))
        })
        .collect()
}

/// The numeric table as a 2-D f64 `.npy`: the columns of the CSV but the texts `strategy` and `reason`, with
/// `inverse` as 0 (pinv) or 1 (dyn).
pub fn rows_npy(rows: &[Row], t: Table) -> anyhow::Result<Vec<u8>> {
    let cols = table(t);
    let mut data = Vec::new();
    for r in rows {
        data.extend(cols.iter().filter_map(|c| c.get(r).npy()));
    }
    let width = cols
        .iter()
        .filter(|c| !matches!(c, Col::Strategy | Col::Reason))
        .count();
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        use npyz::WriterBuilder;
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[rows.len() as u64, width as u64])
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data)?;
        w.finish()?;
    }
    Ok(buf.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The study's size check counts no fewer columns than the table has.
    #[test]
    fn the_size_check_bounds_the_columns() {
        for n in 3..=40 {
            assert!(
                columns(Table { n, spatial: true }).len() as u64
                    <= super::super::config::max_columns(n),
                "n = {n}"
            );
        }
    }

    /// The typed columns hold exactly what the CSV writes, column by column and row by row.
    #[test]
    fn column_values_are_the_csv_columns() {
        let rows: Vec<Row> = (0..3)
            .map(|i| Row {
                index: i,
                disturbance: i / 2,
                inverse: if i == 1 { "pinv" } else { "dyn" }.into(),
                strategy: if i == 1 { "pinv-inertia" } else { "dyn" }.into(),
                optimised: i % 2 == 1,
                link: i + 1,
                dist: 0.1 * i as f64,
                q0: vec![1.0 / 3.0, -2.5],
                max_e: 1e-3 * i as f64,
                e_at: [0.5, f64::NAN, 2.0, 3.0],
                diverged: i == 2,
                reason: if i == 2 { "a, b".into() } else { String::new() },
                ..Row::blank(2)
            })
            .collect();
        let t = Table::planar(2);
        let cols = column_values(&rows, t);
        assert_eq!(
            cols.iter().map(|c| c.0.clone()).collect::<Vec<_>>(),
            columns(t)
        );
        let csv = rows_csv(&rows, t);
        let lines: Vec<Vec<&str>> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect();
        for (j, (name, col)) in cols.iter().enumerate() {
            let text: Vec<String> = match col {
                Column::Ints(v) => v.iter().map(|x| x.to_string()).collect(),
                Column::Flags(v) => v.iter().map(|&b| (b as u8).to_string()).collect(),
                Column::Numbers(v) => v.iter().map(|x| format!("{x}")).collect(),
                Column::Texts(v) => v.iter().map(|s| s.replace(',', ";")).collect(),
            };
            let want: Vec<String> = lines.iter().map(|l| l[j].to_string()).collect();
            assert_eq!(text, want, "column {name}");
        }
        assert_eq!(
            cols[2].1,
            Column::Texts(vec!["dyn".into(), "pinv".into(), "dyn".into()])
        );
    }
}
