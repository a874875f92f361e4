//! The JSON Schemas of the recording's topics. `foxglove.SceneUpdate` and `foxglove.Log` are
//! Foxglove's message definitions in full (every field of every primitive, as Foxglove's schema
//! reference defines them, with its enums), so that any JSON Schema tool reads the recording as
//! Foxglove does, not only the fields this recording fills; `swarm.*` are the runtime's own.

use serde_json::{json, Map, Value};

/// A JSON Schema object titled `title` whose properties are `fields`, each `(name, schema,
/// description)`.
fn object(title: &str, description: &str, fields: &[(&str, Value, &str)]) -> Value {
    let mut properties = Map::new();
    for (name, schema, about) in fields {
        let mut schema = schema.clone();
        if let Value::Object(o) = &mut schema {
            o.insert("description".into(), Value::from(*about));
        }
        properties.insert((*name).into(), schema);
    }
    json!({"title": title, "description": description, "type": "object",
           "properties": properties})
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn number() -> Value {
    json!({"type": "number"})
}

fn boolean() -> Value {
    json!({"type": "boolean"})
}

fn string() -> Value {
    json!({"type": "string"})
}

fn uint32() -> Value {
    json!({"type": "integer", "minimum": 0, "maximum": u32::MAX})
}

/// An integer enum: `(name, value, description)` per member.
fn enumeration(title: &str, members: &[(&str, u32, &str)]) -> Value {
    let one_of: Vec<Value> = members
        .iter()
        .map(|(name, value, about)| json!({"title": name, "const": value, "description": about}))
        .collect();
    json!({"title": title, "type": "integer", "oneOf": one_of})
}

pub fn time() -> Value {
    object(
        "time",
        "Timestamp",
        &[
            ("sec", uint32(), "Seconds"),
            (
                "nsec",
                json!({"type": "integer", "minimum": 0, "maximum": 999_999_999}),
                "Nanoseconds",
            ),
        ],
    )
}

fn duration() -> Value {
    object(
        "duration",
        "Duration",
        &[
            (
                "sec",
                json!({"type": "integer", "minimum": i32::MIN, "maximum": i32::MAX}),
                "Seconds",
            ),
            (
                "nsec",
                json!({"type": "integer", "minimum": 0, "maximum": 999_999_999}),
                "Nanoseconds",
            ),
        ],
    )
}

fn xyz(title: &str, description: &str) -> Value {
    object(
        title,
        description,
        &[
            ("x", number(), "x coordinate"),
            ("y", number(), "y coordinate"),
            ("z", number(), "z coordinate"),
        ],
    )
}

fn vector3() -> Value {
    xyz(
        "foxglove.Vector3",
        "A vector in 3D space that represents a direction only",
    )
}

fn point3() -> Value {
    xyz(
        "foxglove.Point3",
        "A point representing a position in 3D space",
    )
}

fn pose() -> Value {
    let quaternion = object(
        "foxglove.Quaternion",
        "A quaternion representing a rotation in 3D space",
        &[
            ("x", number(), "x value"),
            ("y", number(), "y value"),
            ("z", number(), "z value"),
            ("w", number(), "w value"),
        ],
    );
    object(
        "foxglove.Pose",
        "A position and orientation for an object or reference frame in 3D space",
        &[
            ("position", vector3(), "Point denoting position in 3D space"),
            (
                "orientation",
                quaternion,
                "Quaternion denoting orientation in 3D space",
            ),
        ],
    )
}

fn color() -> Value {
    let unit = || json!({"type": "number", "minimum": 0, "maximum": 1});
    object(
        "foxglove.Color",
        "A color in RGBA format",
        &[
            ("r", unit(), "Red value between 0 and 1"),
            ("g", unit(), "Green value between 0 and 1"),
            ("b", unit(), "Blue value between 0 and 1"),
            ("a", unit(), "Alpha value between 0 and 1"),
        ],
    )
}

fn arrow() -> Value {
    object(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        &[
            ("pose", pose(), "Position of the arrow's tail and orientation of the arrow. Identity orientation means the arrow points in the +x direction."),
            ("shaft_length", number(), "Length of the arrow shaft"),
            ("shaft_diameter", number(), "Diameter of the arrow shaft"),
            ("head_length", number(), "Length of the arrow head"),
            ("head_diameter", number(), "Diameter of the arrow head"),
            ("color", color(), "Color of the arrow"),
        ],
    )
}

fn sized(title: &str, description: &str) -> Value {
    object(
        title,
        description,
        &[
            ("pose", pose(), "Position of the center and orientation"),
            ("size", vector3(), "Size along each axis"),
            ("color", color(), "Color"),
        ],
    )
}

fn cylinder() -> Value {
    object(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        &[
            ("pose", pose(), "Position of the center of the cylinder and orientation of the cylinder. The flat face(s) are perpendicular to the z-axis."),
            ("size", vector3(), "Size of the cylinder's bounding box"),
            ("bottom_scale", number(), "0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bottom of the bounding box"),
            ("top_scale", number(), "0-1, ratio of the diameter of the cylinder's top face (max z) to the top of the bounding box"),
            ("color", color(), "Color of the cylinder"),
        ],
    )
}

fn line() -> Value {
    let kind = enumeration(
        "foxglove.LineType",
        &[
            (
                "LINE_STRIP",
                0,
                "Connected line segments: 0-1, 1-2, ..., (n-1)-n",
            ),
            (
                "LINE_LOOP",
                1,
                "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0",
            ),
            (
                "LINE_LIST",
                2,
                "Individual line segments: 0-1, 2-3, 4-5, ...",
            ),
        ],
    );
    object(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        &[
            ("type", kind, "Drawing primitive to use for lines"),
            ("pose", pose(), "Origin of lines relative to reference frame"),
            ("thickness", json!({"type": "number", "minimum": 0}), "Line thickness"),
            ("scale_invariant", boolean(), "Indicates whether `thickness` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"),
            ("points", array(point3()), "Points along the line"),
            ("color", color(), "Solid color to use for the whole line. One of `color` or `colors` must be provided."),
            ("colors", array(color()), "Per-point colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided."),
            ("indices", array(uint32()), "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data. If omitted or empty, indexing will not be used."),
        ],
    )
}

fn triangles() -> Value {
    object(
        "foxglove.TriangleListPrimitive",
        "A primitive representing a set of triangles or a surface tiled by triangles",
        &[
            ("pose", pose(), "Origin of triangles relative to reference frame"),
            ("points", array(point3()), "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)"),
            ("color", color(), "Solid color to use for the whole shape. One of `color` or `colors` must be provided."),
            ("colors", array(color()), "Per-vertex colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided."),
            ("indices", array(uint32()), "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data. If omitted or empty, indexing will not be used."),
        ],
    )
}

fn text() -> Value {
    object(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        &[
            ("pose", pose(), "Position of the center of the text box and orientation of the text. Identity orientation means the text is oriented in the xy-plane and flows from -x to +x."),
            ("billboard", boolean(), "Whether the text should respect `pose.orientation` (false) or always face the camera (true)"),
            ("font_size", number(), "Font size (height of one line of text)"),
            ("scale_invariant", boolean(), "Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"),
            ("color", color(), "Color of the text"),
            ("text", string(), "Text"),
        ],
    )
}

fn model() -> Value {
    object(
        "foxglove.ModelPrimitive",
        "A primitive representing a 3D model file loaded from an external URL or embedded data",
        &[
            ("pose", pose(), "Origin of model relative to reference frame"),
            ("scale", vector3(), "Scale factor to apply to the model along each axis"),
            ("color", color(), "Solid color to use for the whole model if `override_color` is true."),
            ("override_color", boolean(), "Whether to use the color specified in `color` instead of any materials embedded in the original model."),
            ("url", string(), "URL pointing to model file. One of `url` or `data` should be provided."),
            ("media_type", string(), "[Media type](https://developer.mozilla.org/en-US/docs/Web/HTTP/Basics_of_HTTP/MIME_types) of embedded model (e.g. `model/gltf-binary`). Required if `data` is provided instead of `url`. Overrides the inferred media type if `url` is provided."),
            ("data", json!({"type": "string", "contentEncoding": "base64"}), "Embedded model. One of `url` or `data` should be provided. If `data` is provided, `media_type` must be set to indicate the type of the data."),
        ],
    )
}

fn entity() -> Value {
    let pair = object(
        "foxglove.KeyValuePair",
        "A key with its associated value",
        &[("key", string(), "Key"), ("value", string(), "Value")],
    );
    object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.",
        &[
            ("timestamp", time(), "Timestamp of the entity"),
            ("frame_id", string(), "Frame of reference"),
            ("id", string(), "Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`."),
            ("lifetime", duration(), "Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted."),
            ("frame_locked", boolean(), "Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)"),
            ("metadata", array(pair), "Additional user-provided metadata associated with the entity. Keys must be unique."),
            ("arrows", array(arrow()), "Arrow primitives"),
            ("cubes", array(sized("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism")), "Cube primitives"),
            ("spheres", array(sized("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid")), "Sphere primitives"),
            ("cylinders", array(cylinder()), "Cylinder primitives"),
            ("lines", array(line()), "Line primitives"),
            ("triangles", array(triangles()), "Triangle list primitives"),
            ("texts", array(text()), "Text primitives"),
            ("models", array(model()), "Model primitives"),
        ],
    )
}

/// `foxglove.SceneUpdate`.
pub fn scene_update() -> Value {
    let deletion_kind = enumeration(
        "foxglove.SceneEntityDeletionType",
        &[
            (
                "MATCHING_ID",
                0,
                "Delete the existing entity on the same topic that has the provided `id`",
            ),
            ("ALL", 1, "Delete all existing entities on the same topic"),
        ],
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        &[
            ("timestamp", time(), "Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted."),
            ("type", deletion_kind, "Type of deletion action to perform"),
            ("id", string(), "Identifier which must match if `type` is `MATCHING_ID`."),
        ],
    );
    object(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        &[
            ("deletions", array(deletion), "Scene entities to delete"),
            (
                "entities",
                array(entity()),
                "Scene entities to add or replace",
            ),
        ],
    )
}

/// `foxglove.Log`.
pub fn log() -> Value {
    let level = enumeration(
        "foxglove.LogLevel",
        &[
            ("UNKNOWN", 0, "Unknown log level"),
            ("DEBUG", 1, "Debug log level"),
            ("INFO", 2, "Info log level"),
            ("WARNING", 3, "Warning log level"),
            ("ERROR", 4, "Error log level"),
            ("FATAL", 5, "Fatal log level"),
        ],
    );
    object(
        "foxglove.Log",
        "A log message",
        &[
            ("timestamp", time(), "Timestamp of log message"),
            ("level", level, "Log level"),
            ("message", string(), "Log message"),
            ("name", string(), "Process or node name"),
            ("file", string(), "Filename"),
            ("line", uint32(), "Line number in the file"),
        ],
    )
}
