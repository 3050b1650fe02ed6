#include "qm_supervisor/launch.hpp"

#include <toml++/toml.h>
#include <unistd.h>
#include <sys/stat.h>

#include <cctype>
#include <climits>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

namespace qm::supervisor {

namespace {

std::string absolute_dir_of(const std::string& path) {
  std::string dir = ".";
  auto slash = path.find_last_of('/');
  if (slash != std::string::npos) dir = slash == 0 ? "/" : path.substr(0, slash);
  char buf[PATH_MAX];
  if (realpath(dir.c_str(), buf)) return buf;
  return dir;
}

std::string where(const toml::node& n) {
  const auto& src = n.source();
  if (src.begin.line == 0) return "";
  return " (line " + std::to_string(src.begin.line) + ")";
}

class Checker {
 public:
  explicit Checker(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& context, const std::string& msg) const {
    throw LaunchError(file_ + ": " + context + ": " + msg);
  }

  void only_keys(const toml::table& t, const std::string& context, const std::set<std::string>& allowed) const {
    for (auto&& [k, v] : t) {
      if (!allowed.count(std::string(k.str()))) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(context, "unknown key '" + std::string(k.str()) + "'" + where(v) + " (allowed: " + list + ")");
      }
    }
  }

  std::optional<std::string> opt_string(const toml::table& t, const std::string& key,
                                        const std::string& context) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_string()) fail(context, "key '" + key + "' must be a string" + where(*n));
    return n->value<std::string>();
  }

  std::optional<bool> opt_bool(const toml::table& t, const std::string& key, const std::string& context) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) fail(context, "key '" + key + "' must be true or false" + where(*n));
    return n->value<bool>();
  }

  std::optional<int> opt_positive_int(const toml::table& t, const std::string& key, const std::string& context) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_integer()) fail(context, "key '" + key + "' must be an integer" + where(*n));
    int64_t v = *n->value<int64_t>();
    if (v <= 0 || v > INT_MAX) fail(context, "key '" + key + "' must be a positive number of milliseconds" + where(*n));
    return static_cast<int>(v);
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

}  // namespace

Vars default_vars(const std::string& launch_path) {
  Vars v;
#ifdef QM_DEFAULT_SOURCE_DIR
  v["QM_SOURCE_DIR"] = QM_DEFAULT_SOURCE_DIR;
#endif
#ifdef QM_DEFAULT_BUILD_DIR
  v["QM_BUILD_DIR"] = QM_DEFAULT_BUILD_DIR;
#endif
  for (const char* name : {"QM_SOURCE_DIR", "QM_BUILD_DIR"}) {
    const char* env = std::getenv(name);
    if (env && *env) v[name] = env;
  }
  v["LAUNCH_DIR"] = absolute_dir_of(launch_path);
  return v;
}

std::string substitute(const std::string& text, const Vars& vars) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size();) {
    if (text[i] == '$' && i + 1 < text.size() && text[i + 1] == '{') {
      size_t end = text.find('}', i + 2);
      if (end == std::string::npos) throw std::invalid_argument("unterminated '${' in \"" + text + "\"");
      std::string name = text.substr(i + 2, end - i - 2);
      auto it = vars.find(name);
      if (it == vars.end()) {
        std::string known;
        for (const auto& [k, _] : vars) known += (known.empty() ? "" : ", ") + ("${" + k + "}");
        throw std::invalid_argument("unknown variable '${" + name + "}' in \"" + text + "\" (known: " + known + ")");
      }
      out += it->second;
      i = end + 1;
    } else {
      out += text[i++];
    }
  }
  return out;
}

LaunchConfig parse_launch(const std::string& toml_text, const std::string& source_name, const Vars& vars) {
  Checker c(source_name);
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << source_name << ":" << e.source().begin.line << ":" << e.source().begin.column
       << ": TOML syntax error: " << e.description();
    throw LaunchError(os.str());
  }

  LaunchConfig cfg;
  cfg.path = source_name;
  c.only_keys(root, "top level", {"run", "process"});

  if (const toml::node* run = root.get("run")) {
    if (!run->is_table()) c.fail("top level", "'run' must be a table ([run])" + where(*run));
    const toml::table& t = *run->as_table();
    c.only_keys(
        t, "[run]",
        {"description", "lcm_url", "telemetry_bus", "heartbeat_timeout_ms", "startup_timeout_ms", "ordered_start"});
    if (auto s = c.opt_string(t, "description", "[run]")) cfg.description = *s;
    if (auto s = c.opt_string(t, "lcm_url", "[run]")) {
      if (s->empty()) c.fail("[run]", "key 'lcm_url' must not be empty");
      cfg.lcm_url = *s;
    }
    if (auto v = c.opt_positive_int(t, "heartbeat_timeout_ms", "[run]")) cfg.heartbeat_timeout_ms = *v;
    if (auto v = c.opt_positive_int(t, "startup_timeout_ms", "[run]")) cfg.startup_timeout_ms = *v;
    if (auto b = c.opt_bool(t, "ordered_start", "[run]")) cfg.ordered_start = *b;
    if (auto b = c.opt_bool(t, "telemetry_bus", "[run]")) cfg.telemetry_bus = *b;
  }

  const toml::node* procs = root.get("process");
  if (!procs) c.fail("top level", "no [[process]] entries: nothing to run");
  if (!procs->is_array_of_tables())
    c.fail("top level", "'process' must be an array of tables ([[process]])" + where(*procs));

  std::set<std::string> names;
  size_t index = 0;
  for (const toml::node& pn : *procs->as_array()) {
    ++index;
    const toml::table& t = *pn.as_table();
    std::string ctx = "[[process]] #" + std::to_string(index);
    ProcessSpec p;
    {
      const toml::node* n = t.get("name");
      if (!n) c.fail(ctx + where(pn), "missing required key 'name'");
      if (!n->is_string()) c.fail(ctx, "key 'name' must be a string" + where(*n));
      p.name = *n->value<std::string>();
      if (p.name.empty()) c.fail(ctx, "key 'name' must not be empty" + where(*n));
      for (char ch : p.name)
        if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.'))
          c.fail(ctx, "name '" + p.name + "' may only contain letters, digits, '_', '-', '.'" + where(*n));
      ctx += " '" + p.name + "'";
      if (!names.insert(p.name).second) c.fail(ctx, "duplicate process name '" + p.name + "'" + where(*n));
    }
    c.only_keys(t, ctx, {"name", "exec", "args", "heartbeat", "on_exit"});
    auto exec = c.opt_string(t, "exec", ctx);
    if (!exec) c.fail(ctx, "missing required key 'exec'");
    if (exec->empty()) c.fail(ctx, "key 'exec' must not be empty");
    try {
      p.exec = substitute(*exec, vars);
    } catch (const std::invalid_argument& e) {
      c.fail(ctx, std::string("key 'exec': ") + e.what());
    }
    if (const toml::node* a = t.get("args")) {
      if (!a->is_array()) c.fail(ctx, "key 'args' must be an array of strings" + where(*a));
      size_t ai = 0;
      for (const toml::node& e : *a->as_array()) {
        if (!e.is_string()) c.fail(ctx, "key 'args': element " + std::to_string(ai) + " must be a string" + where(e));
        try {
          p.args.push_back(substitute(*e.value<std::string>(), vars));
        } catch (const std::invalid_argument& ex) {
          c.fail(ctx, "key 'args': element " + std::to_string(ai) + ": " + ex.what());
        }
        ++ai;
      }
    }
    if (auto b = c.opt_bool(t, "heartbeat", ctx)) p.heartbeat = *b;
    if (auto s = c.opt_string(t, "on_exit", ctx)) {
      if (*s == "fail")
        p.on_exit = OnExit::Fail;
      else if (*s == "finish")
        p.on_exit = OnExit::Finish;
      else
        c.fail(ctx, "key 'on_exit' must be \"fail\" or \"finish\", not \"" + *s + "\"");
    }
    cfg.processes.push_back(std::move(p));
  }
  if (cfg.processes.empty()) c.fail("top level", "no [[process]] entries: nothing to run");
  return cfg;
}

LaunchConfig load_launch_file(const std::string& path) {
  return load_launch_file(path, default_vars(path));
}

LaunchConfig load_launch_file(const std::string& path, const Vars& vars) {
  std::ifstream in(path);
  if (!in) throw LaunchError(path + ": cannot open launch file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_launch(ss.str(), path, vars);
}

static bool is_executable_file(const std::string& p) {
  struct stat st {};
  return stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(p.c_str(), X_OK) == 0;
}

std::string resolve_executable(const std::string& exec, const std::vector<std::string>& search_dirs) {
  if (exec.empty()) return "";
  if (exec.find('/') != std::string::npos) return is_executable_file(exec) ? exec : "";
  for (const auto& d : search_dirs) {
    if (d.empty()) continue;
    std::string p = d + "/" + exec;
    if (is_executable_file(p)) return p;
  }
  const char* path = std::getenv("PATH");
  std::stringstream ps(path ? path : "/usr/local/bin:/usr/bin:/bin");
  std::string d;
  while (std::getline(ps, d, ':')) {
    if (d.empty()) d = ".";
    std::string p = d + "/" + exec;
    if (is_executable_file(p)) return p;
  }
  return "";
}

}  // namespace qm::supervisor
