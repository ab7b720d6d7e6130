extends SceneTree
# Loads an already-imported glTF scene (res:// path in env GODOT_INSPECT_RES) and prints one line
# "GODOT_SUMMARY: {json}": per MeshInstance its name, world AABB and per surface the vertex, colour
# and UV counts, the mean vertex colour and the albedo texture size; and every StaticBody with its
# CollisionShapes (shape class, face count); every NavigationMeshInstance with its polygon and vertex
# counts. Run by godot_import.py.

func _vec(v):
	return [v.x, v.y, v.z]

func _surface(mesh, i):
	var arr = mesh.surface_get_arrays(i)
	var colors = arr[Mesh.ARRAY_COLOR]
	var uv = arr[Mesh.ARRAY_TEX_UV]
	var s = {"vertices": arr[Mesh.ARRAY_VERTEX].size(),
		"colors": 0 if colors == null else colors.size(),
		"uv": 0 if uv == null else uv.size(),
		"mean_color": null, "albedo_texture": null}
	if colors != null and colors.size() > 0:
		var acc = Color(0, 0, 0, 0)
		for c in colors:
			acc += c
		s["mean_color"] = [acc.r / colors.size(), acc.g / colors.size(), acc.b / colors.size()]
	var mat = mesh.surface_get_material(i)
	if mat is SpatialMaterial and mat.albedo_texture != null:
		s["albedo_texture"] = [mat.albedo_texture.get_width(), mat.albedo_texture.get_height()]
	return s

func _collect(node, out):
	if node is MeshInstance and node.mesh != null:
		var box = node.global_transform.xform(node.mesh.get_aabb())
		var surfaces = []
		for i in range(node.mesh.get_surface_count()):
			surfaces.append(_surface(node.mesh, i))
		out.append({"name": node.name, "aabb_position": _vec(box.position), "aabb_size": _vec(box.size),
			"surfaces": surfaces})
	for child in node.get_children():
		_collect(child, out)

func _bodies(node, out):
	# StaticBodies (Godot's importer makes one of a "-colonly" node) and their collision shapes.
	if node is StaticBody:
		var shapes = []
		for child in node.get_children():
			if child is CollisionShape and child.shape != null:
				var entry = {"name": child.name, "shape": child.shape.get_class(), "faces": 0}
				if child.shape is ConcavePolygonShape:
					entry["faces"] = child.shape.get_faces().size() / 3
				shapes.append(entry)
		out.append({"name": node.name, "collision_shapes": shapes})
	for child in node.get_children():
		_bodies(child, out)

func _navmeshes(node, out):
	# NavigationMeshInstances (Godot's importer makes one of a "-navmesh" node) and their polygons.
	if node is NavigationMeshInstance and node.navmesh != null:
		out.append({"name": node.name, "polygons": node.navmesh.get_polygon_count(),
			"vertices": node.navmesh.get_vertices().size()})
	for child in node.get_children():
		_navmeshes(child, out)

func _init():
	var path = OS.get_environment("GODOT_INSPECT_RES")
	var out = {"resource": path, "engine": Engine.get_version_info().string, "error": null}
	var scene = load(path) if ResourceLoader.exists(path) else null
	if not (scene is PackedScene):
		out["error"] = "no imported scene at " + path + " (the editor import failed or never ran)"
	else:
		var root = scene.instance()
		get_root().add_child(root)
		var meshes = []
		_collect(root, meshes)
		out["mesh_instances"] = meshes
		var bodies = []
		_bodies(root, bodies)
		out["static_bodies"] = bodies
		var navs = []
		_navmeshes(root, navs)
		out["navigation_meshes"] = navs
		if meshes.empty():
			out["error"] = "the imported scene has no MeshInstance"
	print("GODOT_SUMMARY: " + to_json(out))
	quit(0 if out["error"] == null else 1)
