/// How a keyframed value is interpolated between keys (glTF sampler semantics).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// The value of the previous key, held until the next key.
    Step,
    /// Linear interpolation; rotations by normalised shortest-path slerp.
    Linear,
    /// Cubic Hermite spline with per-key in and out tangents (value units per second);
    /// rotations are normalised after interpolation.
    CubicSpline,
}

/// Which property of a node a glTF animation channel drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChannelPath {
    /// Translation, metres (3 components).
    Translation,
    /// Rotation quaternion x, y, z, w (4 components).
    Rotation,
    /// Scale factors (3 components).
    Scale,
    /// Morph-target weights (not played).
    Weights,
}

impl ChannelPath {
    /// The glTF name of the path.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ChannelPath::Translation => "translation",
            ChannelPath::Rotation => "rotation",
            ChannelPath::Scale => "scale",
            ChannelPath::Weights => "weights",
        }
    }
}

/// One channel of a glTF animation, decoded from its accessors but not yet validated
/// (validation happens when the animation is played, see `crate::anim`).
#[derive(Clone, Debug, PartialEq)]
pub struct StoredChannel {
    /// Index of the glTF node the channel drives.
    pub node: usize,
    /// The driven property.
    pub path: ChannelPath,
    /// The sampler's interpolation.
    pub interpolation: Interpolation,
    /// Key times, seconds.
    pub times: Vec<f32>,
    /// Output values, `components` numbers per output element (for cubic splines three
    /// elements per key: in-tangent, value, out-tangent).
    pub values: Vec<f32>,
    /// Numbers per output element (3 for translation and scale, 4 for rotation).
    pub components: usize,
}

/// A glTF animation as stored in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredAnimation {
    /// The glTF animation name (or `animation_<index>`).
    pub name: String,
    /// Channels that drive a node, in file order.
    pub channels: Vec<StoredChannel>,
    /// Why the animation's data could not be decoded (a bad accessor, a missing
    /// sampler), if so; playing it is then an error with this message.
    pub problem: Option<String>,
}
