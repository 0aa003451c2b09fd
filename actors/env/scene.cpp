#include "actors/env/scene.h"

namespace pianola::env {
namespace {

// Hand placement of the reference task (facts sheet §2.5): forearms 0.4 m in front of the keys'
// centre line, 0.15 m either side of middle, 0.13 m up, palms down.
HandPlacement placement(Side side) {
  HandPlacement p;
  const double y0 = side == Side::kRight ? 0.15 : -0.15;
  p.pos[0] = 0.4, p.pos[1] = y0, p.pos[2] = 0.13;
  p.quat[0] = -0.5, p.quat[1] = -0.5, p.quat[2] = 0.5, p.quat[3] = 0.5;
  // forearm_tx moves along world +y for both hands: keep the forearm over the keyboard.
  p.tx_range[0] = -kPianoHalfWidth - y0;
  p.tx_range[1] = kPianoHalfWidth - y0;
  return p;
}

Result<int> find_id(const mjModel* m, mjtObj type, const std::string& name, const char* what) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) return internal_error(std::string("generated scene has no ") + what + " '" + name + "'");
  return id;
}

// The scene's MJCF; with `pair_pool` > 0, that many placeholder <pair>s are added for
// ContactBroadphase (they name two key geoms; it rewrites them every physics step).
Result<std::string> scene_document(const SceneConfig& config, HandLayout* right, HandLayout* left, int pair_pool) {
  const auto spec = find_hand(config.hand);
  if (!spec) {
    std::string names;
    for (const auto& h : hand_registry()) names += (names.empty() ? "" : ", ") + h.name;
    return invalid_argument("unknown hand '" + config.hand + "' (known: " + names + ")");
  }
  if (!(config.physics_dt > 0 && config.physics_dt <= 0.05)) {
    return invalid_argument("physics_dt " + num(config.physics_dt) + " s is outside (0, 0.05]");
  }
  for (Side side : {Side::kRight, Side::kLeft}) {
    PIANOLA_RETURN_IF_ERROR(
        check_placement(placement(side))
            .with_context(std::string("placing the ") + (side == Side::kRight ? "right" : "left") + " hand"));
  }
  MjcfParts parts = build_piano(config.physics_dt);
  HandModel rh = spec->build(Side::kRight, placement(Side::kRight));
  HandModel lh = spec->build(Side::kLeft, placement(Side::kLeft));
  parts += rh.parts;
  parts += lh.parts;
  if (right) *right = rh.layout;
  if (left) *left = lh.layout;
  // Euler, Newton, pyramidal cones and 100 iterations are MuJoCo's defaults; impratio 10 is the
  // hand model's (facts sheet §0).
  const std::string header = "<option timestep=\"" + num(config.physics_dt) +
                             "\" impratio=\"10\" gravity=\"0 0 -9.81\"/>\n"
                             "<size njmax=\"1000\" nconmax=\"200\"/>\n";
  for (int i = 0; i < pair_pool; ++i)
    parts.contact += "<pair geom1=\"piano_key_geom_0\" geom2=\"piano_key_geom_1\"/>\n";
  return assemble_mjcf("pianola_piano_" + spec->name, header, parts);
}

}  // namespace

Result<std::string> scene_xml(const SceneConfig& config, HandLayout* right, HandLayout* left) {
  return scene_document(config, right, left, 0);
}

Result<std::shared_ptr<const Scene>> build_scene(const SceneConfig& config) {
  HandLayout layouts[2];
  auto xml = scene_xml(config, &layouts[0], &layouts[1]);
  if (!xml.ok()) return xml.status();
  auto model = compile_mjcf(*xml, "the scene with hand '" + config.hand + "'");
  if (!model.ok()) return model.status();

  auto scene = std::make_shared<Scene>();
  scene->model = std::move(model).value();
  scene->xml = std::move(xml).value();
  scene->hand = config.hand;
  mjModel* mm = scene->model.get();
  const mjModel* m = mm;
  for (int k = 0; k < kPianoKeys; ++k) {
    const std::string id = std::to_string(k);
    auto j = find_id(m, mjOBJ_JOINT, "piano_key_joint_" + id, "joint");
    auto g = find_id(m, mjOBJ_GEOM, "piano_key_geom_" + id, "geom");
    if (!j.ok()) return j.status();
    if (!g.ok()) return g.status();
    scene->key_qpos[k] = m->jnt_qposadr[*j];
    scene->key_geoms[k] = *g;
    scene->key_max_angle[k] = m->jnt_range[2 * *j + 1];
  }
  for (int h = 0; h < 2; ++h) {
    const HandLayout& l = layouts[h];
    HandIndices& ix = scene->hands[h];
    for (const auto& a : l.actuators) {
      auto id = find_id(m, mjOBJ_ACTUATOR, a, "actuator");
      if (!id.ok()) return id.status();
      ix.actuators.push_back(*id);
    }
    for (const auto& jn : l.observed_joints) {
      auto id = find_id(m, mjOBJ_JOINT, jn, "joint");
      if (!id.ok()) return id.status();
      ix.joint_qpos.push_back(m->jnt_qposadr[*id]);
    }
    if (l.fingertip_sites.size() != 5) return internal_error("hand '" + config.hand + "' must name 5 fingertip sites");
    for (int f = 0; f < 5; ++f) {
      auto id = find_id(m, mjOBJ_SITE, l.fingertip_sites[f], "site");
      if (!id.ok()) return id.status();
      ix.fingertip_sites[f] = *id;
    }
    for (const auto& b : l.bodies) {
      auto id = find_id(m, mjOBJ_BODY, b, "body");
      if (!id.ok()) return id.status();
      ix.bodies.push_back(*id);
    }
    auto fb = find_id(m, mjOBJ_BODY, l.forearm_body, "body");
    if (!fb.ok()) return fb.status();
    ix.forearm_body = *fb;
  }
  if (!config.hand_collisions) {
    // The hands' bodies are those the layouts list (the ones gravity compensation uses).
    std::vector<bool> hand_body(static_cast<size_t>(m->nbody), false);
    for (const auto& hand : scene->hands)
      for (int b : hand.bodies) hand_body[static_cast<size_t>(b)] = true;
    for (int g = 0; g < m->ngeom; ++g)
      if (hand_body[static_cast<size_t>(m->geom_bodyid[g])] && m->geom_contype[g] != 0) mm->geom_conaffinity[g] = 0;
  }
  if (config.broadphase == Broadphase::kPianola) {
    if (auto why = broadphase_unsupported(m)) {
      scene->broadphase_note = "MuJoCo's own broadphase: " + *why;
    } else {
      if (config.pair_pool < 1) return invalid_argument("scene.pair_pool must be >= 1");
      auto pool_xml = scene_document(config, nullptr, nullptr, config.pair_pool);
      if (!pool_xml.ok()) return pool_xml.status();
      auto pool = compile_mjcf(*pool_xml, "the scene with hand '" + config.hand + "' and its pair pool");
      if (!pool.ok()) return pool.status();
      // The pool model differs from the scene model only in its pairs; the hand-collision switch
      // above lives in contype/conaffinity, which ContactBroadphase reads from the scene model.
      scene->pair_pool = std::move(pool).value();
    }
  }
  scene->sparse_actuation = config.sparse_actuation;
  scene->action_dim = static_cast<int>(scene->hands[0].actuators.size() + scene->hands[1].actuators.size()) + 1;
  return std::shared_ptr<const Scene>(std::move(scene));
}

}  // namespace pianola::env
