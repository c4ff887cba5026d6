// rcnjax's C physics as XLA FFI targets: MuJoCo's C batch API (mujoco/mjbatch.h) called from inside the XLA program.
//
// A model is registered once per process (rcnjax_cphysics_register, from Python through ctypes) under a key, a stable
// hash of the model's bytes that the program carries as an attribute, so a program from the persistent compilation
// cache finds the model of the process that loads it. Per model and batch size the handler keeps one mjBatch, so the
// solver's warm starts live in the members' state rows (mjSTATE_INTEGRATION, float64) that the program carries.
//
//   rcnjax_cphysics_reset_v1(qpos (..., nq) f64, qvel (..., nv) f64) -> (rows (..., nstate) f64, fields (..., nfield) f64)
//     mj_resetData, these positions and velocities, mj_forward (cfrc_ext zero, as after mj_resetData)
//   rcnjax_cphysics_step_v1(rows, ctrl (..., nu) f32, skip (...) pred) -> (rows, fields)
//     the controls of the members not skipped, frame_skip mj_steps of those members alone (mjb_step with ids, on
//     MuJoCo's threads), then mj_rnePostConstraint where the task reads cfrc_ext (mjb_apply on a persistent batch);
//     skipped members' rows come back as given, their fields meaningless
//   rcnjax_cphysics_reset_v2(qpos, qvel, values (..., nvalue) f64) and rcnjax_cphysics_step_v2(rows, ctrl, skip, values)
//     the same, each member on its own model values: `values` are the registered mjModel fields (each flattened, in
//     the registered order) of every member, written into its simulation's model (mjb_expand) where they differ from
//     what it holds, then mj_setConst (mjb_setConst) for those members where a field is one mj_setConst reads
//
// `fields` are the registered MjData fields, each flattened, in the registered order, as MuJoCo left them.

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <mujoco/mjbatch.h>
#include <mujoco/mujoco.h>

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

struct Output {
  std::string name;
  int size;                  // values per simulation
  const mjtNum* data;        // the batch's copy (nsim x size), or nullptr for cfrc_ext
};

struct ModelField {
  std::string name;
  int size;                  // values per simulation
  mjtNum* data;              // the batch's per-simulation values (nsim x size), from mjb_expand
};

struct Sized {               // one batch of nsim simulations and its outputs
  mjBatch* batch = nullptr;
  std::vector<Output> outputs;
  std::vector<ModelField> model_fields;
  std::vector<mjtNum> post;  // cfrc_ext per simulation, written by mj_rnePostConstraint
  ~Sized() { if (batch) mjb_deleteBatch(batch); }
};

struct Entry {               // one registered model
  mjModel* model = nullptr;
  int frame_skip = 1;
  int nthread = 0;
  bool post_constraint = false;
  bool set_const = false;    // a model field is one mj_setConst reads
  int64_t member_steps = 0;  // control steps of single members taken (for tests)
  std::vector<std::string> fields;
  std::vector<std::string> model_fields;
  std::map<int64_t, std::unique_ptr<Sized>> sized;
  std::mutex lock;           // a batch takes one caller at a time (devices may call at once)
  ~Entry() { sized.clear(); if (model) mj_deleteModel(model); }
};

std::mutex registry_lock;
std::map<int64_t, std::unique_ptr<Entry>>& registry() {
  static auto* r = new std::map<int64_t, std::unique_ptr<Entry>>();
  return *r;
}

Entry* find(int64_t key) {
  std::lock_guard<std::mutex> guard(registry_lock);
  auto it = registry().find(key);
  return it == registry().end() ? nullptr : it->second.get();
}

ffi::Error error(const std::string& message) {
  return ffi::Error(ffi::ErrorCode::kInternal, "rcnjax C physics: " + message);
}

// The batch of nsim simulations of `entry` (made on first use), or nullptr with `message` set.
Sized* batch_of(Entry* entry, int64_t nsim, std::string* message) {
  auto& slot = entry->sized[nsim];
  if (slot) return slot.get();
  auto sized = std::make_unique<Sized>();
  mjBatchConfig config;
  mjb_defaultConfig(&config);
  config.nthread = entry->nthread;
  config.persistent = entry->post_constraint;
  char err[512] = "";
  sized->batch = mjb_makeBatch(entry->model, static_cast<int>(nsim), &config, err, sizeof(err));
  if (!sized->batch) {
    *message = std::string("mjb_makeBatch failed: ") + err;
    entry->sized.erase(nsim);
    return nullptr;
  }
  for (const auto& name : entry->fields) {
    if (name == "cfrc_ext") {
      sized->outputs.push_back({name, static_cast<int>(6 * entry->model->nbody), nullptr});
      sized->post.assign(static_cast<size_t>(nsim) * 6 * entry->model->nbody, 0.0);
      continue;
    }
    int size = 0, elemsize = 0;
    void* data = mjb_output(sized->batch, name.c_str(), &size, &elemsize);
    if (!data || elemsize != static_cast<int>(sizeof(mjtNum))) {
      *message = "MjData field '" + name + "' cannot be an output (not a mjtNum field of mjData)";
      entry->sized.erase(nsim);
      return nullptr;
    }
    sized->outputs.push_back({name, size, static_cast<const mjtNum*>(data)});
  }
  for (const auto& name : entry->model_fields) {
    int size = 0, elemsize = 0;
    void* data = mjb_expand(sized->batch, name.c_str(), &size, &elemsize);
    if (!data || elemsize != static_cast<int>(sizeof(mjtNum))) {
      *message = "mjModel field '" + name + "' cannot take per-simulation values (not a mjtNum field of mjModel)";
      entry->sized.erase(nsim);
      return nullptr;
    }
    sized->model_fields.push_back({name, size, static_cast<mjtNum*>(data)});
  }
  slot = std::move(sized);
  return slot.get();
}

int nfield(const Sized* sized) {
  int total = 0;
  for (const auto& out : sized->outputs) total += out.size;
  return total;
}

int nvalue(const Sized* sized) {
  int total = 0;
  for (const auto& field : sized->model_fields) total += field.size;
  return total;
}

// Failed simulations as one message naming the first (MuJoCo's mjb_status / mjb_error).
std::string failures(mjBatch* batch, const int* ids, int nid) {
  const int* status = mjb_status(batch);
  std::ostringstream text;
  int count = 0, first = -1;
  for (int k = 0; k < nid; ++k) {
    int i = ids ? ids[k] : k;
    if (status[i]) { if (first < 0) first = i; ++count; }
  }
  text << count << " simulation(s) failed; member " << first << ": " << mjb_error(batch, first);
  return text.str();
}

// Writes each member's model values (nsim x nvalue) into its simulation's model where they differ from what it
// holds, members `ids` (nullptr: all), then mj_setConst on the members changed where the entry needs it; returns
// an empty message, or what failed.
std::string apply_values(Entry* entry, Sized* sized, const double* values, const int* ids, int nid) {
  int width = nvalue(sized);
  std::vector<int> changed;
  for (int k = 0; k < nid; ++k) {
    int i = ids ? ids[k] : k;
    const double* row = values + static_cast<int64_t>(i) * width;
    bool differs = false;
    for (const auto& field : sized->model_fields) {
      mjtNum* held = field.data + static_cast<int64_t>(i) * field.size;
      if (std::memcmp(held, row, sizeof(mjtNum) * field.size)) {
        std::memcpy(held, row, sizeof(mjtNum) * field.size);
        differs = true;
      }
      row += field.size;
    }
    if (differs) changed.push_back(i);
  }
  if (entry->set_const && !changed.empty() &&
      mjb_setConst(sized->batch, changed.data(), static_cast<int>(changed.size()))) {
    return failures(sized->batch, changed.data(), static_cast<int>(changed.size()));
  }
  return "";
}

void post_constraint(const mjModel* m, mjData* d, int sim, void* arg) {
  mj_rnePostConstraint(m, d);
  auto* post = static_cast<std::vector<mjtNum>*>(arg);
  std::memcpy(post->data() + static_cast<size_t>(sim) * 6 * m->nbody, d->cfrc_ext, sizeof(mjtNum) * 6 * m->nbody);
}

void write_fields(const Sized* sized, int64_t nsim, int width, double* out) {
  int offset = 0;
  for (const auto& field : sized->outputs) {
    const mjtNum* source = field.data ? field.data : sized->post.data();
    for (int64_t i = 0; i < nsim; ++i) {
      std::memcpy(out + i * width + offset, source + i * field.size, sizeof(mjtNum) * field.size);
    }
    offset += field.size;
  }
}

// Copies one state component (mjtState bit) of every row from `values` (nsim x size) into the batch's rows.
bool write_component(mjBatch* batch, int component, const double* values, int64_t nsim, int expected) {
  int size = 0;
  mjtNum* first = mjb_stateComponent(batch, component, &size);
  if (!first || size != expected) return false;
  int nstate = mjb_nstate(batch);
  for (int64_t i = 0; i < nsim; ++i) {
    std::memcpy(first + i * nstate, values + i * size, sizeof(mjtNum) * size);
  }
  return true;
}

// `values`: every member's model values, or nullptr (the v1 targets, on a model registered without model fields).
ffi::Error Reset(int64_t key, const double* qpos, const double* qvel, int64_t nqpos, const double* values,
                 int64_t nvalues, ffi::ResultBuffer<ffi::F64> rows, ffi::ResultBuffer<ffi::F64> fields) {
  Entry* entry = find(key);
  if (!entry) return error("no model registered under key " + std::to_string(key) + " in this process");
  std::lock_guard<std::mutex> guard(entry->lock);
  const mjModel* m = entry->model;
  int64_t nsim = nqpos / m->nq;
  std::string message;
  Sized* sized = batch_of(entry, nsim, &message);
  if (!sized) return error(message);
  mjBatch* batch = sized->batch;
  int nstate = mjb_nstate(batch);
  if (static_cast<int64_t>(rows->element_count()) != nsim * nstate) return error("rows have the wrong size");
  if ((values != nullptr) != !sized->model_fields.empty() || (values && nvalues != nsim * nvalue(sized))) {
    return error("model values do not match the model's registered fields");
  }
  if (values && !(message = apply_values(entry, sized, values, nullptr, static_cast<int>(nsim))).empty()) {
    return error(message);
  }
  if (mjb_reset(batch, nullptr, static_cast<int>(nsim), nullptr, mjSTAGE_NONE)) {
    return error(failures(batch, nullptr, static_cast<int>(nsim)));
  }
  if (!write_component(batch, mjSTATE_QPOS, qpos, nsim, m->nq) ||
      !write_component(batch, mjSTATE_QVEL, qvel, nsim, m->nv)) {
    return error("qpos or qvel does not match the model");
  }
  if (mjb_forward(batch, nullptr, static_cast<int>(nsim), mjSTAGE_ACC)) {
    return error(failures(batch, nullptr, static_cast<int>(nsim)));
  }
  std::fill(sized->post.begin(), sized->post.end(), 0.0);
  std::memcpy(rows->typed_data(), mjb_state(batch), sizeof(mjtNum) * nsim * nstate);
  write_fields(sized, nsim, nfield(sized), fields->typed_data());
  return ffi::Error::Success();
}

ffi::Error Step(int64_t key, ffi::Buffer<ffi::F64> rows_in, ffi::Buffer<ffi::F32> ctrl, ffi::Buffer<ffi::PRED> skip,
                const double* values, int64_t nvalues, ffi::ResultBuffer<ffi::F64> rows,
                ffi::ResultBuffer<ffi::F64> fields) {
  Entry* entry = find(key);
  if (!entry) return error("no model registered under key " + std::to_string(key) + " in this process");
  std::lock_guard<std::mutex> guard(entry->lock);
  const mjModel* m = entry->model;
  int64_t nsim = static_cast<int64_t>(skip.element_count());
  std::string message;
  Sized* sized = batch_of(entry, nsim, &message);
  if (!sized) return error(message);
  mjBatch* batch = sized->batch;
  int nstate = mjb_nstate(batch);
  if (static_cast<int64_t>(rows_in.element_count()) != nsim * nstate ||
      static_cast<int64_t>(ctrl.element_count()) != nsim * m->nu) {
    return error("rows or controls do not match the model");
  }
  if ((values != nullptr) != !sized->model_fields.empty() || (values && nvalues != nsim * nvalue(sized))) {
    return error("model values do not match the model's registered fields");
  }
  mjtNum* state = mjb_state(batch);
  std::memcpy(state, rows_in.typed_data(), sizeof(mjtNum) * nsim * nstate);
  int size = 0;
  mjtNum* first_ctrl = mjb_stateComponent(batch, mjSTATE_CTRL, &size);
  const bool* skipped = skip.typed_data();
  const float* action = ctrl.typed_data();
  std::vector<int> ids;
  ids.reserve(nsim);
  for (int64_t i = 0; i < nsim; ++i) {
    if (skipped[i]) continue;
    ids.push_back(static_cast<int>(i));
    for (int j = 0; j < m->nu; ++j) first_ctrl[i * nstate + j] = static_cast<mjtNum>(action[i * m->nu + j]);
  }
  int nid = static_cast<int>(ids.size());
  entry->member_steps += nid;
  if (nid && values && !(message = apply_values(entry, sized, values, ids.data(), nid)).empty()) {
    return error(message);
  }
  if (nid) {
    if (mjb_step(batch, ids.data(), nid, entry->frame_skip, mjSTAGE_NONE)) {
      return error(failures(batch, ids.data(), nid));
    }
    if (entry->post_constraint &&
        mjb_apply(batch, ids.data(), nid, post_constraint, &sized->post, 0)) {
      return error(failures(batch, ids.data(), nid));
    }
  }
  std::memcpy(rows->typed_data(), state, sizeof(mjtNum) * nsim * nstate);
  write_fields(sized, nsim, nfield(sized), fields->typed_data());
  return ffi::Error::Success();
}

ffi::Error ResetV1(int64_t key, ffi::Buffer<ffi::F64> qpos, ffi::Buffer<ffi::F64> qvel,
                   ffi::ResultBuffer<ffi::F64> rows, ffi::ResultBuffer<ffi::F64> fields) {
  return Reset(key, qpos.typed_data(), qvel.typed_data(), static_cast<int64_t>(qpos.element_count()), nullptr, 0,
               rows, fields);
}

ffi::Error ResetV2(int64_t key, ffi::Buffer<ffi::F64> qpos, ffi::Buffer<ffi::F64> qvel, ffi::Buffer<ffi::F64> values,
                   ffi::ResultBuffer<ffi::F64> rows, ffi::ResultBuffer<ffi::F64> fields) {
  return Reset(key, qpos.typed_data(), qvel.typed_data(), static_cast<int64_t>(qpos.element_count()),
               values.typed_data(), static_cast<int64_t>(values.element_count()), rows, fields);
}

ffi::Error StepV1(int64_t key, ffi::Buffer<ffi::F64> rows_in, ffi::Buffer<ffi::F32> ctrl, ffi::Buffer<ffi::PRED> skip,
                  ffi::ResultBuffer<ffi::F64> rows, ffi::ResultBuffer<ffi::F64> fields) {
  return Step(key, rows_in, ctrl, skip, nullptr, 0, rows, fields);
}

ffi::Error StepV2(int64_t key, ffi::Buffer<ffi::F64> rows_in, ffi::Buffer<ffi::F32> ctrl, ffi::Buffer<ffi::PRED> skip,
                  ffi::Buffer<ffi::F64> values, ffi::ResultBuffer<ffi::F64> rows, ffi::ResultBuffer<ffi::F64> fields) {
  return Step(key, rows_in, ctrl, skip, values.typed_data(), static_cast<int64_t>(values.element_count()), rows,
              fields);
}

}  // namespace

XLA_FFI_DEFINE_HANDLER_SYMBOL(rcnjax_cphysics_reset_v1, ResetV1,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("key")
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());

XLA_FFI_DEFINE_HANDLER_SYMBOL(rcnjax_cphysics_step_v1, StepV1,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("key")
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::PRED>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());

XLA_FFI_DEFINE_HANDLER_SYMBOL(rcnjax_cphysics_reset_v2, ResetV2,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("key")
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());

XLA_FFI_DEFINE_HANDLER_SYMBOL(rcnjax_cphysics_step_v2, StepV2,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("key")
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::PRED>>()
                                  .Arg<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>()
                                  .Ret<ffi::Buffer<ffi::F64>>());

extern "C" {

// The MuJoCo version this library was built against (mjVERSION_HEADER), to compare with the running one.
int rcnjax_cphysics_mujoco_version() { return mjVERSION_HEADER; }

// Registers a copy of `model` under `key` (once per key; a second call with the same key keeps the first), stepping
// `frame_skip` mj_steps per control step on `nthread` threads (<= 0: one per CPU), with the MjData `fields`
// (comma-separated) as outputs and the mjModel `model_fields` (comma-separated, maybe none) per member (the v2
// targets), `set_const` where one of them is an input of mj_setConst. Returns the number of values per simulation
// of the fields, or -1 with `err` set.
int rcnjax_cphysics_register(int64_t key, const mjModel* model, int frame_skip, const char* fields,
                             const char* model_fields, int set_const, int nthread, char* err, int err_size) {
  std::lock_guard<std::mutex> guard(registry_lock);
  auto& slot = registry()[key];
  if (!slot) {
    auto entry = std::make_unique<Entry>();
    entry->model = mj_copyModel(nullptr, model);
    if (!entry->model) {
      std::snprintf(err, err_size, "mj_copyModel failed");
      registry().erase(key);
      return -1;
    }
    entry->frame_skip = frame_skip;
    entry->nthread = nthread;
    std::stringstream names(fields);
    std::string name;
    while (std::getline(names, name, ',')) {
      if (name.empty()) continue;
      entry->fields.push_back(name);
      if (name == "cfrc_ext") entry->post_constraint = true;
    }
    std::stringstream model_names(model_fields);
    while (std::getline(model_names, name, ',')) {
      if (!name.empty()) entry->model_fields.push_back(name);
    }
    entry->set_const = set_const != 0;
    slot = std::move(entry);
  }
  std::string message;
  std::lock_guard<std::mutex> entry_guard(slot->lock);
  Sized* sized = batch_of(slot.get(), 1, &message);
  if (!sized) {
    std::snprintf(err, err_size, "%s", message.c_str());
    return -1;
  }
  return nfield(sized);
}

// Control steps of single members taken on the model under `key` in this process (-1: no such model).
int64_t rcnjax_cphysics_member_steps(int64_t key) {
  Entry* entry = find(key);
  if (!entry) return -1;
  std::lock_guard<std::mutex> guard(entry->lock);
  return entry->member_steps;
}

}  // extern "C"
