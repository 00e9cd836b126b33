//! Integration tests of `raymap::anim` and the retained scene graph: the bundled scenes at
//! rest, the shared animated samples against their facts, the example animation files, and
//! clean errors naming the problem for malformed animation input.

use std::path::{Path, PathBuf};

use raymap::load::{LoadOptions, load_scene};
use raymap::scene::Scene;

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn load(path: &Path) -> Scene {
    load_scene(path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Everything the world transforms produce, as raw bits, for exact comparison.
fn placement_bits(s: &Scene) -> Vec<u32> {
    let mut bits = Vec::new();
    for i in &s.instances {
        bits.extend(i.world_from_object.to_cols_array().map(f32::to_bits));
        bits.extend(i.object_from_world.to_cols_array().map(f32::to_bits));
        bits.extend(i.normal_to_world.to_cols_array().map(f32::to_bits));
        bits.push(u32::from(i.flips_winding));
    }
    for c in &s.cameras {
        bits.extend(c.world_from_camera.to_cols_array().map(f32::to_bits));
        bits.push(c.yfov.to_bits());
    }
    for l in &s.punctual_lights {
        bits.extend(format!("{l:?}").bytes().map(u32::from));
    }
    bits
}

#[test]
fn recomputing_world_transforms_at_rest_changes_no_bit() {
    for name in ["cornell-box.gltf", "cornell-glass.gltf", "large-room.glb"] {
        let rest = load(&bundled(name));
        let mut again = rest.clone();
        again.update_world_transforms();
        assert_eq!(placement_bits(&rest), placement_bits(&again), "{name}");
        assert!(!rest.graph.nodes.is_empty());
        // Every instance, camera and light hangs on exactly one node occurrence.
        let placed: usize = rest.graph.nodes.iter().map(|n| n.instances.len()).sum();
        assert_eq!(placed, rest.instances.len(), "{name}");
        let cams: usize = rest.graph.nodes.iter().map(|n| n.cameras.len()).sum();
        assert_eq!(cams, rest.cameras.len(), "{name}");
        assert_eq!(
            rest.graph.lights.len(),
            rest.punctual_lights.len(),
            "{name}"
        );
    }
}

#[test]
fn nodes_are_found_by_name() {
    let s = load(&bundled("cornell-box.gltf"));
    let i = s.node_by_name("short_block").unwrap();
    let node = &s.graph.nodes[i];
    assert_eq!(node.instances.len(), 1);
    assert_eq!(s.instances[node.instances[0]].name, "short_block");
    let c = s.node_by_name("camera").unwrap();
    assert_eq!(s.graph.nodes[c].cameras, vec![0]);
    assert_eq!(s.node_by_name("no_such_node"), None);
}
