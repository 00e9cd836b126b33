//! The engine: a scene with its photon paths and ray map, edited between frames and
//! brought up to date incrementally.
//!
//! ```no_run
//! use raymap::engine::{Engine, EngineSettings};
//! use raymap::load::{LoadOptions, load_scene};
//! use raymap::math::{Affine3A, Vec3};
//!
//! let scene = load_scene("scenes/cornell-box.gltf".as_ref(), &LoadOptions::default())?;
//! let mut engine = Engine::new(scene, EngineSettings::default())?;
//! let rest = engine.scene().instances[engine.object_index("short_block")?].world_from_object;
//! for tick in 0..10 {
//!     let offset = Affine3A::from_translation(Vec3::new(0.01 * tick as f32, 0.0, 0.0));
//!     engine.set_transform("short_block", offset * rest)?;
//!     let stats = engine.update()?;
//!     println!("{}", serde_json::to_string(&stats).unwrap_or_default());
//! }
//! # Ok::<(), raymap::Error>(())
//! ```
//!
//! # Edits and updates
//! Edits ([`Engine::set_transform`], [`Engine::add_object`], [`Engine::remove_object`],
//! [`Engine::set_material`], [`Engine::set_light`]) are checked and applied to
//! [`Engine::scene`] at once; the accelerator, the light set, the photon paths and the ray
//! map follow at the next [`Engine::update`] (see [`crate::dynamic`] for the algorithm).
//! After every update the path store equals, bit for bit, a full retrace of the current
//! scene with the same settings.
//!
//! # Addressing objects
//! An object is an instance of a mesh ([`crate::scene::Instance`]). It can be addressed
//! by its index in `scene().instances`, by its name (which must then be unique) or by its
//! [`ObjectId`]. Removing an object shifts the indices of the later ones down by one;
//! names and ids stay valid.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

use crate::dynamic::validate::{
    check_light, check_material, check_mesh, check_placement, check_scene, check_transform,
};
use crate::dynamic::{
    ObjectChange, SceneChanges, StoreDelta, UpdateStats, UpdateTarget, changes, object_boxes,
    swept_box,
};
use crate::error::{Error, Result};
use crate::frame_cache::{
    FrameCache, FrameChanges, FrameInputs, FrameStats, GatherRule, Quantum, RestRadius,
};
use crate::image::Image;
use crate::math::Affine3A;
use crate::paths::PathStore;
use crate::photon::{PhotonSettings, trace_photons};
use crate::raymap::{QueryScratch, RayMap, RayMapSettings};
use crate::render::{
    DensityCache, DensityMaps, DensitySettings, DensitySource, DensityStats, Neighbourhood,
    RenderSettings, render_density,
};
use crate::scene::{Camera, Instance, Light, Material, Mesh, Scene};
use crate::shading::PreparedScene;

/// The render's cached density maps are dropped (and built afresh by the next render)
/// instead of patched when an update replaced (removed plus added) more than 1/this of
/// the stored rays: they are refined far more finely than the engine's box-query map,
/// and each replaced ray costs a patch a walk through that refinement.
const CACHE_REBUILD_FRACTION: usize = 2;

/// Settings of an [`Engine`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EngineSettings {
    /// Photon tracing (path count N, seed, depth, roulette); fixed for the engine's life.
    pub photons: PhotonSettings,
    /// The ray map's settings (its `extension`, metres, also sets the root box padding).
    pub ray_map: RayMapSettings,
    /// Check every update's search against the exact test applied to every stored ray
    /// ([`UpdateStats::cross_check`]); slow, for tests.
    pub cross_check: bool,
    /// Keep the indirect photon rays of the scene as given to [`Engine::new`] (the rest
    /// pose), from which [`Estimate::RestRadius`] takes its radii. Costs a copy of those
    /// rays and a ray map over them; without it that estimate is refused. Off by default.
    pub keep_rest_rays: bool,
    /// Refine the engine's ray map ahead of the first edits at [`Engine::new`]
    /// ([`RayMap::refine_ahead`]: the splits every object's first swept-box query would
    /// make), so that the first edit costs what a later one does. Costs time at
    /// `Engine::new` (at 10⁶ paths, seconds) and map memory; off for an engine that is
    /// rendered and never updated. On by default.
    pub refine_ahead: bool,
}

impl Default for EngineSettings {
    /// Default photon settings and ray map, no cross-check.
    fn default() -> Self {
        EngineSettings {
            photons: PhotonSettings::default(),
            ray_map: RayMapSettings::DEFAULT,
            cross_check: false,
            keep_rest_rays: false,
            refine_ahead: true,
        }
    }
}

/// A stable handle of an object (instance): valid until the object is removed, unaffected
/// by other objects' removal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct ObjectId(u64);

impl ObjectId {
    /// The raw value (objects of the initial scene get 0, 1, … in instance order; later
    /// additions count on).
    #[must_use]
    pub fn get(self) -> u64 {
        self.0
    }
}

/// How an edit names its object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectRef<'a> {
    /// Index into `scene().instances` (shifts when an earlier object is removed).
    Index(usize),
    /// The instance's name (its glTF node name); must name exactly one instance.
    Name(&'a str),
    /// A stable handle.
    Id(ObjectId),
}

impl From<usize> for ObjectRef<'_> {
    fn from(i: usize) -> Self {
        ObjectRef::Index(i)
    }
}

impl<'a> From<&'a str> for ObjectRef<'a> {
    fn from(name: &'a str) -> Self {
        ObjectRef::Name(name)
    }
}

impl From<ObjectId> for ObjectRef<'_> {
    fn from(id: ObjectId) -> Self {
        ObjectRef::Id(id)
    }
}

/// The mesh of an added object.
#[derive(Clone, Debug)]
pub enum MeshSource {
    /// Another instance of `scene().meshes[i]` (shared, not copied, unless a material is
    /// given).
    Existing(u32),
    /// A new mesh (object space, metres); its `bounds` are recomputed.
    New(Mesh),
}

/// An object to add: a mesh placed in the world.
#[derive(Clone, Debug)]
pub struct NewObject {
    /// Instance name (for addressing by name; its `node` index is `usize::MAX`, as it
    /// comes from no glTF node).
    pub name: String,
    /// The mesh.
    pub mesh: MeshSource,
    /// A material for every triangle, appended to `scene().materials`; the mesh is then
    /// copied (an existing one) or its own material indices are replaced. `None` keeps the
    /// mesh's material indices.
    pub material: Option<Material>,
    /// Object space → world space; finite and invertible.
    pub world_from_object: Affine3A,
}

/// How [`Engine::render`] estimates density from the photon rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Estimate {
    /// The classic estimate: the k nearest rays at every point, queried again every frame
    /// (any changed ray may move a neighbourhood's radius).
    #[default]
    Knn,
    /// An updatable estimate: each point's radius is the k-th nearest distance among the
    /// indirect rays of the rest pose ([`EngineSettings::keep_rest_rays`]), and the rays
    /// within it are summed exactly, so a render after edits recomputes only the samples
    /// and terms the edits reached (see [`crate::frame_cache`]); caustics use the k
    /// nearest caustic rays within that radius. Needs the ray map, k nearest neighbours
    /// and no final gathering.
    RestRadius,
}

/// Bytes an engine's photon-path side holds ([`Engine::memory`]); the kept render state
/// (density maps, camera side) is not counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EngineMemory {
    /// The path store: ray slots, live versions, path lists ([`PathStore::heap_bytes`]).
    pub store_bytes: usize,
    /// The ray map the updates' box queries search: nodes and leaf references as its
    /// budget charges them ([`RayMap::memory_bytes`]).
    pub ray_map_bytes: usize,
    /// The box queries' scratch ([`crate::raymap::QueryScratch::heap_bytes`]).
    pub scratch_bytes: usize,
    /// The rest pose's indirect rays and their map, if kept (shared with engines made by
    /// [`Engine::with_rest`]).
    pub rest_bytes: usize,
}

/// An image from [`Engine::render`] with what the render did.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The image, linear RGB radiance.
    pub image: Image,
    /// Per-phase figures of a classic render ([`Estimate::Knn`]).
    pub density: Option<DensityStats>,
    /// What an incremental render ([`Estimate::RestRadius`]) recomputed, and its time per
    /// phase.
    pub frame: Option<FrameStats>,
}

/// Density-render options for [`Engine::render`]; the photons are the engine's.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image size, samples, seed, depth.
    pub image: RenderSettings,
    /// The gathering structure and metric.
    pub source: DensitySource,
    /// Neighbourhood size of each estimate (k nearest or a radius in metres).
    pub neighbourhood: Neighbourhood,
    /// Gather rays per visible point (0 = direct visualization).
    pub final_gather: u32,
    /// Extend rays by each kNN estimate's own radius, capped by the ray map's extension
    /// ([`DensitySettings::radius_extension`]).
    pub radius_extension: bool,
    /// The density estimate.
    pub estimate: Estimate,
}

/// A scene with its photon paths and ray map; see the module docs.
pub struct Engine {
    prepared: PreparedScene,
    settings: EngineSettings,
    /// The photon paths. Shared with the density maps while a render runs, so a render
    /// does not copy them; updates get it back unshared (`Arc::make_mut`).
    store: Arc<PathStore>,
    map: RayMap,
    scratch: QueryScratch,
    /// The last update started the ray map afresh instead of patching it.
    map_restarted: bool,
    /// The density ray maps of the last render, patched by every update since (see
    /// [`DensityCache`]); `None` before the first render or after a restart.
    density: Mutex<Option<DensityCache>>,
    /// The kept camera side of the last incremental render ([`Estimate::RestRadius`]).
    frame: Mutex<Option<FrameCache>>,
    /// What changed since that render (collected by every update while a frame is kept).
    pending: Mutex<FrameChanges>,
    /// The rest pose's indirect rays, for [`Estimate::RestRadius`].
    rest: Option<RestRadius>,
    /// Id of each instance of the (edited) scene.
    ids: Vec<ObjectId>,
    /// Id of each instance of the scene the store was traced in (the accelerator's).
    traced_ids: Vec<ObjectId>,
    /// Materials and punctual lights the store was traced with.
    traced_materials: Vec<Material>,
    traced_lights: Vec<Light>,
    next_id: u64,
    edited: bool,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("objects", &self.ids.len())
            .field("paths", &self.store.path_count())
            .field("rays", &self.store.ray_count())
            .field("map_nodes", &self.map.node_count())
            .field("pending_edits", &self.edited)
            .finish()
    }
}

impl Engine {
    /// Prepares `scene` (BVHs, light set), traces `settings.photons.photons` paths and
    /// builds the ray map over them (root box: the scene bounds, padded).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for settings out of range, and for a scene that a load
    /// would not give: a malformed mesh, an instance whose transform is not finite and
    /// invertible or carries its mesh beyond ±[`crate::scene::MAX_WORLD_COORDINATE`]
    /// metres, an invalid light or material.
    pub fn new(scene: Scene, settings: EngineSettings) -> Result<Engine> {
        Self::build(scene, settings, None)
    }

    /// [`Engine::new`] with the rest rays of another engine (its [`Engine::rest_radius`]),
    /// so that [`Estimate::RestRadius`] renders of this engine's scene equal those of the
    /// engine the rest rays came from — a fresh engine per frame of one animation.
    ///
    /// Engines sharing rest rays may render at once: a render that finds the shared rest
    /// map taken gathers from a map of its own over the same rays, with the same image
    /// ([`RestRadius`]).
    ///
    /// # Errors
    /// As [`Engine::new`], and [`Error::InvalidSetting`] when the rest rays were indexed
    /// with another ray extension.
    pub fn with_rest(scene: Scene, settings: EngineSettings, rest: RestRadius) -> Result<Engine> {
        if rest.extension().to_bits() != settings.ray_map.extension.to_bits() {
            return Err(Error::InvalidSetting(format!(
                "the rest rays were indexed with a ray extension of {} m, not {} m",
                rest.extension(),
                settings.ray_map.extension
            )));
        }
        Self::build(scene, settings, Some(rest))
    }

    fn build(scene: Scene, settings: EngineSettings, rest: Option<RestRadius>) -> Result<Engine> {
        let ext = settings.ray_map.extension;
        if !(ext.is_finite() && ext >= 0.0) {
            return Err(Error::InvalidSetting(format!(
                "ray extension {ext} must be finite and non-negative"
            )));
        }
        if settings.photons.photons > crate::photon::MAX_PHOTONS {
            return Err(Error::InvalidSetting(format!(
                "{} photon paths are more than the {} an engine takes",
                settings.photons.photons,
                crate::photon::MAX_PHOTONS
            )));
        }
        let fraction = settings.ray_map.max_child_fraction;
        if !(fraction > 0.5 && fraction <= 1.0) {
            return Err(Error::InvalidSetting(format!(
                "ray map max_child_fraction {fraction} must lie in (0.5, 1]"
            )));
        }
        if settings.ray_map.max_leaf_rays == 0 {
            return Err(Error::InvalidSetting(
                "ray map leaves must hold at least one ray".into(),
            ));
        }
        // A scene posed or built by hand must meet what a loaded one does.
        check_scene(&scene)?;
        let prepared = PreparedScene::new(scene);
        let store = trace_photons(&prepared, &settings.photons);
        // The engine's own map answers box queries only, which ask the store about every
        // answer anyway and so skip stale references: let its patches defer filtering
        // large leaves.
        let map_settings = RayMapSettings {
            defer_large_leaf_removals: true,
            reserve_leaf_growth: true,
            ..settings.ray_map
        };
        let mut map = RayMap::new(
            &store,
            RayMap::root_box_for(prepared.scene.bounds(), ext),
            map_settings,
        );
        // Split the leaves around every object as the box queries of its first edit would,
        // so that the first edit does not split its way down from the root
        // (docs/benchmarks.md, "At scale": first edits).
        let mut scratch = QueryScratch::default();
        if settings.refine_ahead {
            let root = map.bounds();
            map.refine_ahead(&store, &object_boxes(&prepared.accel, &root), &mut scratch);
        }
        let ids: Vec<ObjectId> = (0..prepared.scene.instances.len() as u64)
            .map(ObjectId)
            .collect();
        let rest = rest.or_else(|| {
            settings
                .keep_rest_rays
                .then(|| RestRadius::new(&store, prepared.scene.bounds(), ext))
        });
        Ok(Engine {
            frame: Mutex::new(None),
            pending: Mutex::new(FrameChanges::default()),
            rest,
            traced_materials: prepared.scene.materials.clone(),
            traced_lights: prepared.scene.punctual_lights.clone(),
            next_id: ids.len() as u64,
            traced_ids: ids.clone(),
            ids,
            prepared,
            settings,
            store: Arc::new(store),
            map,
            scratch,
            map_restarted: false,
            density: Mutex::new(None),
            edited: false,
        })
    }

    /// The rest pose's indirect rays ([`EngineSettings::keep_rest_rays`]), to share with a
    /// fresh engine of the same animation ([`Engine::with_rest`]).
    #[must_use]
    pub fn rest_radius(&self) -> Option<&RestRadius> {
        self.rest.as_ref()
    }

    /// The settings the engine was made with.
    #[must_use]
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }

    /// The current scene, edits included.
    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.prepared.scene
    }

    /// The prepared scene. Its `accel` and `lights` describe the scene as of the last
    /// update (or construction); edits since are in its `scene` only.
    #[must_use]
    pub fn prepared(&self) -> &PreparedScene {
        &self.prepared
    }

    /// The photon paths as of the last update.
    #[must_use]
    pub fn store(&self) -> &PathStore {
        &self.store
    }

    /// The ray map over [`Engine::store`].
    #[must_use]
    pub fn ray_map(&self) -> &RayMap {
        &self.map
    }

    /// Bytes held by the engine's photon-path side (see [`EngineMemory`]).
    #[must_use]
    pub fn memory(&self) -> EngineMemory {
        EngineMemory {
            store_bytes: self.store.heap_bytes(),
            ray_map_bytes: self.map.memory_bytes(),
            scratch_bytes: self.scratch.heap_bytes(),
            rest_bytes: self.rest.as_ref().map_or(0, RestRadius::heap_bytes),
        }
    }

    /// The store and the ray map, the map mutable for lazily refining (`&mut`) queries.
    pub fn store_and_ray_map(&mut self) -> (&PathStore, &mut RayMap) {
        (&*self.store, &mut self.map)
    }

    /// True when the scene was edited since the last update.
    #[must_use]
    pub fn has_pending_edits(&self) -> bool {
        self.edited
    }

    /// The index in `scene().instances` of the object `object`.
    pub fn object_index<'a>(&self, object: impl Into<ObjectRef<'a>>) -> Result<usize> {
        let instances = &self.prepared.scene.instances;
        match object.into() {
            ObjectRef::Index(i) if i < instances.len() => Ok(i),
            ObjectRef::Index(i) => Err(Error::InvalidEdit(format!(
                "object {i} does not exist (the scene has {} objects)",
                instances.len()
            ))),
            ObjectRef::Id(id) => self.ids.iter().position(|&x| x == id).ok_or_else(|| {
                Error::InvalidEdit(format!("object id {} does not exist (removed?)", id.0))
            }),
            ObjectRef::Name(name) => {
                let hits: Vec<usize> = (0..instances.len())
                    .filter(|&i| instances[i].name == name)
                    .collect();
                match hits.as_slice() {
                    [i] => Ok(*i),
                    [] => {
                        let known: Vec<&str> = instances.iter().map(|i| i.name.as_str()).collect();
                        Err(Error::InvalidEdit(format!(
                            "no object is named `{name}`; the objects are: {}",
                            known.join(", ")
                        )))
                    }
                    _ => Err(Error::InvalidEdit(format!(
                        "`{name}` names {} objects (indices {hits:?}); address one by index or id",
                        hits.len()
                    ))),
                }
            }
        }
    }

    /// The stable id of the object `object`.
    pub fn object_id<'a>(&self, object: impl Into<ObjectRef<'a>>) -> Result<ObjectId> {
        Ok(self.ids[self.object_index(object)?])
    }

    /// Places object `object` at `world_from_object` (object space → world, metres), which
    /// must be finite and invertible.
    pub fn set_transform<'a>(
        &mut self,
        object: impl Into<ObjectRef<'a>>,
        world_from_object: Affine3A,
    ) -> Result<()> {
        check_transform(&world_from_object)?;
        let i = self.object_index(object)?;
        let scene = &self.prepared.scene;
        check_placement(
            &scene.meshes[scene.instances[i].mesh as usize],
            &world_from_object,
        )?;
        self.prepared.scene.instances[i].set_transform(world_from_object);
        self.edited = true;
        Ok(())
    }

    /// Adds an object (see [`NewObject`]) at the end of `scene().instances`; returns its id.
    /// Nothing changes when the object is refused.
    pub fn add_object(&mut self, object: NewObject) -> Result<ObjectId> {
        check_transform(&object.world_from_object)?;
        let scene = &self.prepared.scene;
        if let Some(m) = &object.material {
            check_material(m, scene.textures.len())?;
        }
        let new_material = object
            .material
            .as_ref()
            .map(|_| scene.materials.len() as u32);
        let materials = scene.materials.len() + usize::from(new_material.is_some());
        // The mesh to push, if any, and the mesh index the instance uses.
        let (push, mesh_index) = match object.mesh {
            MeshSource::Existing(i) => {
                let Some(mesh) = scene.meshes.get(i as usize) else {
                    return Err(Error::InvalidEdit(format!(
                        "mesh {i} does not exist (the scene has {} meshes)",
                        scene.meshes.len()
                    )));
                };
                match new_material {
                    Some(m) => {
                        let mut copy = mesh.clone();
                        copy.triangle_materials = vec![m; copy.triangles.len()];
                        (Some(copy), scene.meshes.len() as u32)
                    }
                    None => (None, i),
                }
            }
            MeshSource::New(mut mesh) => {
                if let Some(m) = new_material {
                    mesh.triangle_materials = vec![m; mesh.triangles.len()];
                }
                check_mesh(&mesh, materials)?;
                mesh.update_bounds();
                (Some(mesh), scene.meshes.len() as u32)
            }
        };
        let placed = push
            .as_ref()
            .unwrap_or_else(|| &scene.meshes[mesh_index as usize]);
        check_placement(placed, &object.world_from_object)?;
        let scene = &mut self.prepared.scene;
        if let Some(m) = object.material {
            scene.materials.push(m);
        }
        if let Some(mesh) = push {
            scene.meshes.push(mesh);
        }
        scene.instances.push(Instance::new(
            object.name,
            usize::MAX,
            mesh_index,
            object.world_from_object,
        ));
        let id = ObjectId(self.next_id);
        self.next_id += 1;
        self.ids.push(id);
        self.edited = true;
        Ok(id)
    }

    /// Removes object `object`. Later objects' indices shift down by one (in
    /// `scene().instances` and in the node hierarchy, whose node no longer places it);
    /// every id and name stays valid. Its mesh and materials stay in the scene (other
    /// instances may share them; unused ones cost memory only).
    pub fn remove_object<'a>(&mut self, object: impl Into<ObjectRef<'a>>) -> Result<()> {
        let i = self.object_index(object)?;
        let scene = &mut self.prepared.scene;
        scene.instances.remove(i);
        for node in &mut scene.graph.nodes {
            node.instances.retain(|&x| x != i);
            for x in &mut node.instances {
                if *x > i {
                    *x -= 1;
                }
            }
        }
        self.ids.remove(i);
        self.edited = true;
        Ok(())
    }

    /// Replaces material `index` of `scene().materials` (every triangle using it changes).
    pub fn set_material(&mut self, index: usize, material: Material) -> Result<()> {
        let scene = &mut self.prepared.scene;
        if index >= scene.materials.len() {
            return Err(Error::InvalidEdit(format!(
                "material {index} does not exist (the scene has {} materials)",
                scene.materials.len()
            )));
        }
        check_material(&material, scene.textures.len())?;
        scene.materials[index] = material;
        self.edited = true;
        Ok(())
    }

    /// Replaces punctual light `index` of `scene().punctual_lights` (to move it or change
    /// its colour, power or kind).
    pub fn set_light(&mut self, index: usize, light: Light) -> Result<()> {
        let scene = &mut self.prepared.scene;
        if index >= scene.punctual_lights.len() {
            return Err(Error::InvalidEdit(format!(
                "light {index} does not exist (the scene has {} punctual lights)",
                scene.punctual_lights.len()
            )));
        }
        check_light(&light)?;
        scene.punctual_lights[index] = light;
        self.edited = true;
        Ok(())
    }

    /// What changed since the last update, in traced-scene and edited-scene indices.
    fn changes(&self) -> SceneChanges {
        let scene = &self.prepared.scene;
        let accel = &self.prepared.accel;
        let now: HashMap<ObjectId, usize> = self
            .ids
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect();
        let mut out = SceneChanges::default();
        let mut removed = false;
        for (old, id) in self.traced_ids.iter().enumerate() {
            let before = Some((old as u32, accel.instance_bounds(old)));
            match now.get(id) {
                None => {
                    removed = true;
                    out.objects.push(ObjectChange {
                        old: before,
                        new: None,
                    });
                }
                Some(&new) => {
                    let inst = &scene.instances[new];
                    if accel.instance_mesh(old) != inst.mesh
                        || !changes::same_transform(
                            &accel.instance_transform(old),
                            &inst.world_from_object,
                        )
                    {
                        out.objects.push(ObjectChange {
                            old: before,
                            new: Some(new as u32),
                        });
                    }
                }
            }
        }
        let traced: std::collections::HashSet<ObjectId> = self.traced_ids.iter().copied().collect();
        for (new, id) in self.ids.iter().enumerate() {
            if !traced.contains(id) {
                out.objects.push(ObjectChange {
                    old: None,
                    new: Some(new as u32),
                });
            }
        }
        out.instances_changed = removed || self.ids.len() != self.traced_ids.len();
        if removed {
            out.renumber = self
                .traced_ids
                .iter()
                .map(|id| now.get(id).map(|&i| i as u32))
                .collect();
        }
        out.materials = (0..self.traced_materials.len())
            .filter(|&m| !changes::same_material(&self.traced_materials[m], &scene.materials[m]))
            .map(|m| m as u32)
            .collect();
        out.lights = (0..self.traced_lights.len())
            .filter(|&l| !changes::same_light(&self.traced_lights[l], &scene.punctual_lights[l]))
            .map(|l| l as u32)
            .collect();
        out
    }

    /// True when an object that changed (moved, added or removed) emits light, or a
    /// changed material emits light before or after the change: the light set's points
    /// move or its powers change.
    fn emitters_changed(&self, changes: &SceneChanges) -> bool {
        let scene = &self.prepared.scene;
        let emits = |mesh: u32| {
            scene.meshes.get(mesh as usize).is_some_and(|m| {
                m.triangle_materials
                    .iter()
                    .any(|&t| scene.materials[t as usize].is_emissive())
            })
        };
        let traced_emits = |mesh: u32| {
            scene.meshes.get(mesh as usize).is_some_and(|m| {
                m.triangle_materials.iter().any(|&t| {
                    self.traced_materials
                        .get(t as usize)
                        .is_some_and(Material::is_emissive)
                })
            })
        };
        changes.objects.iter().any(|c| {
            c.old
                .is_some_and(|(i, _)| traced_emits(self.prepared.accel.instance_mesh(i as usize)))
                || c.new
                    .is_some_and(|i| emits(scene.instances[i as usize].mesh))
        }) || changes.materials.iter().any(|&m| {
            scene.materials[m as usize].is_emissive()
                || self.traced_materials[m as usize].is_emissive()
        }) || (changes.instances_changed
            && self
                .prepared
                .lights
                .lights
                .iter()
                .any(|l| matches!(l, crate::scene::LightRef::Area { .. })))
    }

    /// Brings the accelerator, the light set, the photon paths and the ray map up to date
    /// with the edits since the last update, reshooting only the paths they affect (see
    /// [`crate::dynamic`]). Afterwards the store equals a full retrace of the current scene.
    pub fn update(&mut self) -> Result<UpdateStats> {
        let changes = self.changes();
        let keeps_frame = self
            .frame
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .is_some();
        let old_lights = (keeps_frame && !changes.is_empty()).then(|| self.prepared.lights.clone());
        let emitters_moved = keeps_frame && self.emitters_changed(&changes);
        let (stats, delta) = crate::dynamic::update(
            UpdateTarget {
                prepared: &mut self.prepared,
                // Unshared between renders (the maps give their handles back), so this
                // does not copy.
                store: {
                    debug_assert_eq!(Arc::strong_count(&self.store), 1);
                    Arc::make_mut(&mut self.store)
                },
                map: &mut self.map,
                scratch: &mut self.scratch,
                refine_search: !self.map_restarted,
            },
            &changes,
            &self.settings.photons,
            self.settings.cross_check,
        );
        if !changes.is_empty() {
            self.map_restarted = stats.map_rebuilt;
        }
        if keeps_frame && !changes.is_empty() {
            let root = self.map.bounds();
            let accel = &self.prepared.accel;
            let lights = !changes.lights.is_empty()
                || emitters_moved
                || old_lights.is_none_or(|old| {
                    !crate::dynamic::changes::same_light_set(&old, &self.prepared.lights)
                });
            let (removed, added, rays_unknown) = match &delta {
                StoreDelta::Replaced(r) => (
                    r.removed.iter().map(|(_, ray)| *ray).collect(),
                    r.added.iter().map(|(_, ray)| *ray).collect(),
                    false,
                ),
                StoreDelta::Restarted => (Vec::new(), Vec::new(), true),
            };
            self.pending
                .get_mut()
                .unwrap_or_else(PoisonError::into_inner)
                .merge(
                    FrameChanges {
                        swept: changes
                            .objects
                            .iter()
                            .map(|c| swept_box(c, accel, &root))
                            .collect(),
                        materials: changes.materials.clone(),
                        lights,
                        removed,
                        added,
                        rays_unknown,
                    },
                    self.store.ray_count() / 2,
                );
        }
        let cache = self
            .density
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner);
        match (&delta, cache.as_mut()) {
            (StoreDelta::Replaced(r), Some(c))
                if r.replaced() * CACHE_REBUILD_FRACTION <= self.store.ray_count() =>
            {
                // Renders that keep their frame query the indirect map by range only.
                c.patch(&self.store, &r.removed, &r.added, keeps_frame);
            }
            (_, None) => {}
            _ => *cache = None,
        }
        self.traced_ids.clone_from(&self.ids);
        self.traced_materials
            .clone_from(&self.prepared.scene.materials);
        self.traced_lights
            .clone_from(&self.prepared.scene.punctual_lights);
        self.edited = false;
        Ok(stats)
    }

    /// Renders the current scene by direct visualization of density estimates from the
    /// engine's photon paths.
    ///
    /// With [`Estimate::Knn`] ([`render_density`]) and the ray map, k nearest neighbours
    /// and no final gathering, the indirect and caustic trees are kept between renders and
    /// patched by every update ([`DensityCache`]), so a render reuses the refinement of
    /// the previous one; the image equals that of maps built afresh. Other settings build
    /// their maps per call.
    ///
    /// With [`Estimate::RestRadius`] the render also keeps every pixel sample's camera
    /// side, and the next render with the same camera and settings recomputes only the
    /// samples and density terms the updates since reached ([`crate::frame_cache`]); its
    /// image equals, bit for bit, a render of the same scene from scratch.
    ///
    /// Renders may run at once (from several threads, or nested in parallel jobs): one of
    /// them uses and keeps the maps and the frame, the others build their own and keep
    /// nothing, with the same images; none waits for another.
    ///
    /// # Errors
    /// When edits are pending (call [`Engine::update`] first), the image settings are
    /// invalid, or [`Estimate::RestRadius`] is asked without the rest rays or with
    /// settings it does not serve.
    pub fn render(&self, camera: &Camera, options: &RenderOptions) -> Result<Rendered> {
        if self.edited {
            return Err(Error::InvalidSetting(
                "the scene was edited since the last update; call update() before render()".into(),
            ));
        }
        options.image.validate()?;
        let density = DensitySettings {
            photons: self.settings.photons,
            source: options.source,
            neighbourhood: options.neighbourhood,
            extension: self.settings.ray_map.extension,
            radius_extension: options.radius_extension,
            final_gather: options.final_gather,
        };
        if options.estimate == Estimate::RestRadius {
            return self.render_incremental(camera, options, &density);
        }
        // Another render holding the kept maps (possibly on this thread: a render inside a
        // parallel job can be entered again by work stealing) would block this one, or
        // deadlock it: this one builds its own maps instead, with the same image.
        if DensityCache::serves(&density)
            && let Some(mut slot) = self.kept_density()
        {
            let mut cache = self.take_density_cache(&mut slot, density.extension);
            cache.drop_stale(&self.store);
            let mut maps = DensityMaps::from_cache(
                &self.prepared,
                Arc::clone(&self.store),
                cache,
                &density,
                camera,
                &options.image,
            );
            let image = render_density(&self.prepared, &mut maps, camera, &options.image, &|_| {});
            let stats = maps.stats().clone();
            *slot = maps.into_cache();
            return Ok(Rendered {
                image,
                density: Some(stats),
                frame: None,
            });
        }
        let mut maps = DensityMaps::from_store(
            &self.prepared,
            &self.store,
            &density,
            camera,
            &options.image,
        );
        let image = render_density(&self.prepared, &mut maps, camera, &options.image, &|_| {});
        Ok(Rendered {
            image,
            density: Some(maps.stats().clone()),
            frame: None,
        })
    }

    /// The slot of the kept density maps, or `None` while another render holds it. The
    /// other locks of a render (the kept frame, the pending changes) are taken only while
    /// holding this one, and the rest rays' map is only tried (`RestRadius::try_map`), so
    /// renders never wait for each other.
    fn kept_density(&self) -> Option<std::sync::MutexGuard<'_, Option<DensityCache>>> {
        match self.density.try_lock() {
            Ok(guard) => Some(guard),
            Err(std::sync::TryLockError::Poisoned(e)) => Some(e.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => None,
        }
    }

    /// The kept density maps if they fit the current scene, else new ones.
    fn take_density_cache(&self, slot: &mut Option<DensityCache>, extension: f32) -> DensityCache {
        let bounds = self.prepared.scene.bounds();
        match slot.take() {
            Some(c) if c.fits(bounds, extension) => c,
            _ => DensityCache::new(&self.store, bounds, extension),
        }
    }

    /// [`Engine::render`] with [`Estimate::RestRadius`].
    fn render_incremental(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        density: &DensitySettings,
    ) -> Result<Rendered> {
        let Some(rest) = &self.rest else {
            return Err(Error::InvalidSetting(
                "the rest-radius estimate needs the rest pose's rays (EngineSettings::keep_rest_rays)".into(),
            ));
        };
        let (DensitySource::RayMap(metric), Neighbourhood::Nearest { k, caustic_k }, 0) =
            (density.source, density.neighbourhood, density.final_gather)
        else {
            return Err(Error::InvalidSetting(
                "the rest-radius estimate needs the ray map, k nearest neighbours and no final gathering".into(),
            ));
        };
        let rule = GatherRule {
            metric,
            estimator: density.source.estimator(),
            k,
            caustic_k,
            radius_extension: density.radius_extension,
        };
        let paths = self.store.path_count().max(1) as f64;
        let quantum = Quantum::for_path_power(
            f64::from(self.prepared.lights.total_power().average()) / paths,
        );
        // While another render holds the kept maps and frame (see `render`), this one
        // renders from scratch with maps of its own and keeps nothing: the same image.
        let Some(mut slot) = self.kept_density() else {
            let bounds = self.prepared.scene.bounds();
            let mut maps = DensityCache::new(&self.store, bounds, density.extension);
            let root = maps.maps().0.bounds();
            let inputs = FrameInputs {
                scene: &self.prepared,
                camera,
                settings: &options.image,
                rule,
                store: &self.store,
                maps: &mut maps,
                rest,
                quantum,
            };
            let (_, image, stats) = FrameCache::render_new(inputs, root);
            return Ok(Rendered {
                image,
                density: None,
                frame: Some(stats),
            });
        };
        let mut maps = self.take_density_cache(&mut slot, density.extension);
        let mut frame = self.frame.lock().unwrap_or_else(PoisonError::into_inner);
        let root = maps.maps().0.bounds();
        let inputs = FrameInputs {
            scene: &self.prepared,
            camera,
            settings: &options.image,
            rule,
            store: &self.store,
            maps: &mut maps,
            rest,
            quantum,
        };
        let (image, stats) = match frame.as_mut() {
            Some(f) if f.serves(camera, &options.image, &rule, root) => {
                let changes = self.pending.lock().unwrap_or_else(PoisonError::into_inner);
                f.render_update(inputs, &changes)
            }
            _ => {
                let (f, image, stats) = FrameCache::render_new(inputs, root);
                *frame = Some(f);
                (image, stats)
            }
        };
        self.pending
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clear();
        *slot = Some(maps);
        Ok(Rendered {
            image,
            density: None,
            frame: Some(stats),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::{LoadOptions, load_scene};
    use crate::math::Vec3;
    use crate::photon::PhotonSettings;
    use crate::raymap::Metric;
    use crate::render::RenderSettings;

    /// A render that finds the kept maps taken (by a render in progress) renders with its
    /// own instead of waiting, and gets the image the holder would.
    #[test]
    fn a_render_beside_another_neither_waits_nor_differs() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
        let scene = load_scene(&path, &LoadOptions::default()).unwrap();
        let mut settings = EngineSettings {
            photons: PhotonSettings {
                photons: 3000,
                seed: 5,
                ..PhotonSettings::default()
            },
            keep_rest_rays: true,
            ..EngineSettings::default()
        };
        settings.ray_map.extension = 0.01;
        let mut engine = Engine::new(scene, settings).unwrap();
        let camera = engine.scene().cameras[0].clone();
        for estimate in [Estimate::RestRadius, Estimate::Knn] {
            let options = RenderOptions {
                image: RenderSettings {
                    width: 20,
                    height: 20,
                    spp: 2,
                    ..Default::default()
                },
                source: DensitySource::RayMap(Metric::TangentPlane),
                neighbourhood: Neighbourhood::nearest(10),
                final_gather: 0,
                radius_extension: false,
                estimate,
            };
            engine.render(&camera, &options).unwrap();
            let i = engine.object_index("short_block").unwrap();
            let moved = Affine3A::from_translation(Vec3::new(0.03, 0.0, 0.0))
                * engine.scene().instances[i].world_from_object;
            engine.set_transform("short_block", moved).unwrap();
            engine.update().unwrap();
            let beside = {
                let _held = engine.density.lock().unwrap();
                engine.render(&camera, &options).unwrap()
            };
            // The rest rays' map taken as well, or alone (the kept frame then takes in the
            // update with a rest map of its own): the same image again.
            let rest = engine.rest.as_ref().unwrap();
            let both = (estimate == Estimate::RestRadius).then(|| {
                let _maps = engine.density.lock().unwrap();
                let _rest = rest.try_map().unwrap();
                engine.render(&camera, &options).unwrap()
            });
            let rest_taken = (estimate == Estimate::RestRadius).then(|| {
                let _rest = rest.try_map().unwrap();
                engine.render(&camera, &options).unwrap()
            });
            let kept = engine.render(&camera, &options).unwrap();
            for other in [Some(&beside), both.as_ref(), rest_taken.as_ref()]
                .into_iter()
                .flatten()
            {
                assert_eq!(
                    other.image.first_difference(&kept.image),
                    None,
                    "{estimate:?}"
                );
            }
            if let Some(r) = &rest_taken {
                // It took in the update, gathering new points' radii from its own map.
                let stats = r.frame.as_ref().unwrap();
                assert!(!stats.from_scratch && stats.gathered > 0, "{stats:?}");
            }
            if estimate == Estimate::RestRadius {
                assert!(beside.frame.as_ref().unwrap().from_scratch);
                assert!(
                    !kept.frame.as_ref().unwrap().from_scratch,
                    "the kept frame is used"
                );
            }
        }
    }
}
