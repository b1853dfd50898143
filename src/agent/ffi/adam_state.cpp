// The optimiser of the learner: libtorch's own torch::optim::Adam over the critic's one
// flat parameter, with access to its per-parameter state (step, exp_avg, exp_avg_sq),
// which tch does not expose. Checkpoints save that state so a resumed run continues
// Adam bit for bit (SPEC §8). Tensors cross the boundary as `at::Tensor*`, the same
// handles tch uses; every entry point catches C++ exceptions and returns their text.
#include <torch/optim/adam.h>

#include <cstring>
#include <string>

namespace {
char* dup_message(const std::exception& e) {
  std::string s = e.what();
  char* out = static_cast<char*>(std::malloc(s.size() + 1));
  if (out) std::memcpy(out, s.c_str(), s.size() + 1);
  return out;
}
torch::optim::AdamParamState* param_state(torch::optim::Adam* opt) {
  auto& p = opt->param_groups().at(0).params().at(0);
  auto& st = opt->state();
  auto it = st.find(p.unsafeGetTensorImpl());
  if (it == st.end()) return nullptr;
  return static_cast<torch::optim::AdamParamState*>(it->second.get());
}
}  // namespace

extern "C" {

// A new Adam over one parameter; null with *err set on failure.
torch::optim::Adam* uavroute_adam_new(const at::Tensor* param, double lr, double beta1,
                                      double beta2, double eps, char** err) {
  try {
    auto options = torch::optim::AdamOptions(lr).betas({beta1, beta2}).eps(eps);
    return new torch::optim::Adam(std::vector<at::Tensor>{*param}, options);
  } catch (const std::exception& e) {
    *err = dup_message(e);
    return nullptr;
  }
}

void uavroute_adam_free(torch::optim::Adam* opt) { delete opt; }

void uavroute_message_free(char* msg) { std::free(msg); }

char* uavroute_adam_step(torch::optim::Adam* opt) {
  try {
    opt->step();
    return nullptr;
  } catch (const std::exception& e) {
    return dup_message(e);
  }
}

char* uavroute_adam_zero_grad(torch::optim::Adam* opt) {
  try {
    opt->zero_grad();
    return nullptr;
  } catch (const std::exception& e) {
    return dup_message(e);
  }
}

void uavroute_adam_set_lr(torch::optim::Adam* opt, double lr) {
  for (auto& g : opt->param_groups()) {
    static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
  }
}

// Copies of the moments and the step count; returns 0 (outputs untouched) before the
// first step, when torch has created no state yet.
int uavroute_adam_get(torch::optim::Adam* opt, at::Tensor** exp_avg, at::Tensor** exp_avg_sq,
                      int64_t* step) {
  auto* s = param_state(opt);
  if (!s) return 0;
  *exp_avg = new at::Tensor(s->exp_avg().clone());
  *exp_avg_sq = new at::Tensor(s->exp_avg_sq().clone());
  *step = s->step();
  return 1;
}

// Installs saved moments and step count (shapes checked by the caller).
char* uavroute_adam_set(torch::optim::Adam* opt, const at::Tensor* exp_avg,
                        const at::Tensor* exp_avg_sq, int64_t step) {
  try {
    auto& p = opt->param_groups().at(0).params().at(0);
    auto s = std::make_unique<torch::optim::AdamParamState>();
    s->step(step);
    s->exp_avg(exp_avg->to(p.device()).clone(at::MemoryFormat::Preserve));
    s->exp_avg_sq(exp_avg_sq->to(p.device()).clone(at::MemoryFormat::Preserve));
    opt->state()[p.unsafeGetTensorImpl()] = std::move(s);
    return nullptr;
  } catch (const std::exception& e) {
    return dup_message(e);
  }
}
}
