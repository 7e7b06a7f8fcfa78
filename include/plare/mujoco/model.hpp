// SPDX-License-Identifier: MIT
/// @file mujoco/model.hpp
/// @brief MuJoCo 2.2.2 handles: RAII owners of mjModel / mjData, the run-time version check, and
///        loading an MJCF model from a string through the 2.2.2 virtual file system.
///
/// Models are embedded in plare's headers as raw string literals, so an installed plare needs no
/// asset path. MuJoCo 2.2.2 has no "load from string" call; its own test fixture goes through the
/// VFS (heap-allocated: an mjVFS is about 2 MB), and so do we.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/model.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <mujoco/mujoco.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>

#include "plare/config.hpp"
#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

namespace detail {
struct model_deleter {
  void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
};
struct data_deleter {
  void operator()(mjData* d) const noexcept { mj_deleteData(d); }
};
struct vfs_deleter {
  void operator()(mjVFS* v) const noexcept {
    mj_deleteVFS(v);
    delete v;
  }
};
}  // namespace detail

/// Owns an mjModel (read-only once built; share it between threads, never an mjData).
using model_ptr = std::unique_ptr<mjModel, detail::model_deleter>;
/// Owns an mjData (one per thread and per environment).
using data_ptr = std::unique_ptr<mjData, detail::data_deleter>;

/// MuJoCo's default warning handler prints to stdout (and appends to MUJOCO_LOG.TXT), which
/// would corrupt a program's one-line JSON output; plare sends warnings to stderr instead,
/// unless the application installed its own handler.
inline void warning_to_stderr(const char* msg) {
  std::fprintf(stderr, "MuJoCo warning: %s\n", msg);
}
inline void install_warning_handler() {
  if (!mju_user_warning) mju_user_warning = warning_to_stderr;
}

/// Throws unless the MuJoCo library loaded at run time is the one the headers describe: a
/// mismatched libmujoco.so gives silently wrong struct layouts otherwise.
inline void check_version() {
  if (mj_version() != mjVERSION_HEADER)
    throw error("plare: MuJoCo library version " + std::to_string(mj_version()) +
                " does not match the header version " + std::to_string(mjVERSION_HEADER) +
                " plare was compiled against");
}

/// Compiles the MJCF text `xml` into a model. `name` names the model in error messages (and is the
/// file name inside the VFS). A broken model throws `plare::error` carrying MuJoCo's own message.
inline model_ptr load_model_from_string(std::string_view xml,
                                        const std::string& name = "model.xml") {
  check_version();
  install_warning_handler();
  std::unique_ptr<mjVFS, detail::vfs_deleter> vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  if (mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(xml.size())) != 0)
    throw error("plare: MuJoCo VFS could not hold model '" + name + "'");
  const int slot = mj_findFileVFS(vfs.get(), name.c_str());
  if (slot < 0) throw error("plare: MuJoCo VFS lost model '" + name + "'");
  std::memcpy(vfs->filedata[slot], xml.data(), xml.size());
  char err[1024] = {};
  mjModel* m = mj_loadXML(name.c_str(), vfs.get(), err, sizeof err);
  if (!m)
    throw error("plare: MuJoCo could not load model '" + name +
                "': " + (err[0] ? err : "unknown error"));
  return model_ptr(m);
}

/// A deep copy of `m` (environments that change their model, e.g. a randomised object pose, own
/// one).
inline model_ptr copy_model(const mjModel* m) {
  mjModel* c = mj_copyModel(nullptr, m);
  if (!c) throw error("plare: MuJoCo could not copy a model");
  return model_ptr(c);
}

/// A fresh mjData for `m`.
inline data_ptr make_data(const mjModel* m) {
  mjData* d = mj_makeData(m);
  if (!d) throw error("plare: MuJoCo could not allocate mjData");
  return data_ptr(d);
}

/// Id of the named object of type `type` (mjOBJ_BODY, mjOBJ_SITE, ...); throws if the model has
/// none.
inline int require_id(const mjModel* m, int type, const char* name) {
  const int id = mj_name2id(m, type, name);
  if (id < 0) throw error(std::string("plare: MuJoCo model has no object named '") + name + "'");
  return id;
}

}  // namespace mujoco
PLARE_END_NAMESPACE
