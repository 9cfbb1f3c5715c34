//! Reading scenes from JSON and SVG.

use glam::DVec3;
use serde::Deserialize;

use super::{InputError, Scene};
use crate::curve::{Bezier, Hermite};
use crate::error::coordinates;
use crate::tessellate::{MAX_DEGREE, Segment};

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a segment, {\"bezier\": [[x, y], …]} or {\"hermite\": …}"
)]
struct JsonSegment {
    bezier: Option<Vec<Vec<f64>>>,
    #[serde(default, deserialize_with = "hermite")]
    hermite: Option<JsonHermite>,
    #[serde(default)]
    path: u32,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a Hermite segment: 4 points, [p0, p1, t0, t1] or {\"p0\", \"p1\", \"t0\", \"t1\"}"
)]
struct JsonHermite {
    p0: Vec<f64>,
    p1: Vec<f64>,
    t0: Vec<f64>,
    t1: Vec<f64>,
}

/// A Hermite segment's four points, as an object or an array: an array of
/// another length is refused by its length (serde's sequence form of a struct
/// stops after four and leaves "trailing characters").
fn hermite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<JsonHermite>, D::Error> {
    struct Points;
    impl<'de> serde::de::Visitor<'de> for Points {
        // (null is no Hermite segment, as for "bezier".)
        type Value = Option<JsonHermite>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(
                "a Hermite segment: 4 points, [p0, p1, t0, t1] or {\"p0\", \"p1\", \"t0\", \"t1\"}",
            )
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Option<JsonHermite>, A::Error> {
            let mut points: Vec<Vec<f64>> = Vec::with_capacity(4);
            let mut count = 0usize;
            while points.len() < 4 {
                let Some(p) = seq.next_element()? else { break };
                points.push(p);
            }
            while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                count += 1;
            }
            count += points.len();
            match <[Vec<f64>; 4]>::try_from(points) {
                Ok([p0, p1, t0, t1]) if count == 4 => Ok(Some(JsonHermite { p0, p1, t0, t1 })),
                _ => Err(serde::de::Error::invalid_length(
                    count,
                    &"a Hermite segment: 4 points, [p0, p1, t0, t1]",
                )),
            }
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            map: A,
        ) -> Result<Option<JsonHermite>, A::Error> {
            JsonHermite::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(Some)
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Option<JsonHermite>, E> {
            Ok(None)
        }
    }
    d.deserialize_any(Points)
}

/// Reads `{ "segments": [ { "bezier": [[x, y], …], "path": 0 }, { "hermite": { "p0",
/// "p1", "t0", "t1" } } ] }`. Points have 2 or 3 coordinates, one dimension per
/// segment; `bezier` takes 2 to 8 control points; `hermite` also takes its four
/// as an array, `[p0, p1, t0, t1]` (serde's sequence form of a struct); `path`
/// defaults to 0.
pub fn read_json(text: &str) -> Result<Scene, InputError> {
    let mut scene = Scene::default();
    let mut de = serde_json::Deserializer::from_str(text);
    read_json_with(&mut de, usize::MAX, |part| {
        scene.segments.extend(part.segments);
        scene.paths.extend(part.paths);
        Ok(())
    })?;
    Ok(scene)
}

/// [`read_json`] from a reader, segment by segment: `each` is handed the segments
/// in input order, `slice` at a time (the last slice may be shorter; an input with
/// no segments gives no call), so memory does not grow with the input. An error
/// `each` returns stops the reading and is returned as it is. A bad input is found
/// where it is: the slices before it have been handed over already.
pub fn read_json_slices<R: std::io::Read>(
    reader: R,
    slice: usize,
    each: impl FnMut(Scene) -> Result<(), InputError>,
) -> Result<(), InputError> {
    let mut de = serde_json::Deserializer::from_reader(reader);
    read_json_with(&mut de, slice.max(1), each)
}

fn read_json_with<'de, R: serde_json::de::Read<'de>>(
    de: &mut serde_json::Deserializer<R>,
    slice: usize,
    mut each: impl FnMut(Scene) -> Result<(), InputError>,
) -> Result<(), InputError> {
    use serde::de::DeserializeSeed;
    let mut stop = None;
    let result = SceneSeed(SegmentsSeed {
        slice,
        each: &mut each,
        stop: &mut stop,
    })
    .deserialize(&mut *de)
    .and_then(|()| de.end());
    match (stop, result) {
        (Some(e), _) => Err(e),
        (None, Ok(())) => Ok(()),
        (None, Err(e)) => Err(InputError(format!(
            "line {}, column {}: {}",
            e.line(),
            e.column(),
            strip_position(&e.to_string())
        ))),
    }
}

/// The top-level object: its one field, `segments`, read by the [`SegmentsSeed`].
struct SceneSeed<'a, F>(SegmentsSeed<'a, F>);

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::DeserializeSeed<'de>
    for SceneSeed<'_, F>
{
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::Visitor<'de> for SceneSeed<'_, F> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("an object with a \"segments\" array")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        use serde::de::Error;
        let mut segments = Some(self.0);
        while let Some(key) = map.next_key::<std::borrow::Cow<'de, str>>()? {
            if key != "segments" {
                return Err(A::Error::unknown_field(&key, &["segments"]));
            }
            let Some(seed) = segments.take() else {
                return Err(A::Error::duplicate_field("segments"));
            };
            map.next_value_seed(seed)?;
        }
        if segments.is_some() {
            return Err(A::Error::missing_field("segments"));
        }
        Ok(())
    }
}

/// The `segments` array, handed to `each` a slice at a time.
struct SegmentsSeed<'a, F> {
    slice: usize,
    each: &'a mut F,
    stop: &'a mut Option<InputError>,
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::DeserializeSeed<'de>
    for SegmentsSeed<'_, F>
{
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::Visitor<'de>
    for SegmentsSeed<'_, F>
{
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("an array of segments")
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        use serde::de::Error;
        // The error `each` or a segment gives is kept in `stop`; the one handed to
        // serde only unwinds the parse.
        let mut fail = |e: InputError| {
            *self.stop = Some(e);
            A::Error::custom("stopped")
        };
        let mut part = Scene::default();
        let mut index = 0usize;
        while let Some(s) = seq.next_element::<JsonSegment>()? {
            let path = s.path;
            part.segments
                .push(segment_from_json(index, s).map_err(&mut fail)?);
            part.paths.push(path);
            index += 1;
            if part.segments.len() >= self.slice {
                (self.each)(std::mem::take(&mut part)).map_err(&mut fail)?;
            }
        }
        if !part.segments.is_empty() {
            (self.each)(part).map_err(&mut fail)?;
        }
        Ok(())
    }
}

/// One JSON segment checked and converted; errors name its index `i`.
fn segment_from_json(i: usize, s: JsonSegment) -> Result<Segment, InputError> {
    let fail = |m: String| InputError(format!("segment {i}: {m}"));
    Ok(match (s.bezier, s.hermite) {
        (Some(points), None) => {
            if points.len() < 2 || points.len() > MAX_DEGREE + 1 {
                return Err(fail(format!(
                    "\"bezier\" takes 2 to {} control points, got {}",
                    MAX_DEGREE + 1,
                    points.len()
                )));
            }
            Segment::Bezier(Bezier::from_coords(&points).map_err(|e| fail(e.to_string()))?)
        }
        (None, Some(h)) => {
            let coords = [&h.p0, &h.p1, &h.t0, &h.t1];
            let dims: Vec<usize> = coords.iter().map(|c| c.len()).collect();
            for (name, d) in ["p0", "p1", "t0", "t1"].iter().zip(&dims) {
                if *d != 2 && *d != 3 {
                    return Err(fail(format!(
                        "hermite {name} has {}; points have 2 or 3",
                        coordinates(*d)
                    )));
                }
                if *d != dims[0] {
                    return Err(fail(format!(
                        "hermite {name} has {} but p0 has {}; one segment has one dimension",
                        coordinates(*d),
                        dims[0]
                    )));
                }
            }
            let v = |c: &Vec<f64>| DVec3::new(c[0], c[1], c.get(2).copied().unwrap_or(0.0));
            Segment::Hermite(
                Hermite::try_new(v(&h.p0), v(&h.p1), v(&h.t0), v(&h.t1))
                    .map_err(|e| fail(e.to_string()))?,
            )
        }
        (Some(_), Some(_)) => return Err(fail("has both \"bezier\" and \"hermite\"".into())),
        (None, None) => return Err(fail("needs \"bezier\" or \"hermite\"".into())),
    })
}

/// serde_json appends " at line L column C"; the caller puts the position first.
fn strip_position(message: &str) -> &str {
    match message.rfind(" at line ") {
        Some(i) => &message[..i],
        None => message,
    }
}
