// SPDX-License-Identifier: MIT
// A frame selector with the right members but no opt-in tag is not a FrameSelector.
#include <plare/concepts/frame_selector.hpp>

struct my_frames {
#ifdef PLARE_SHOULD_COMPILE
  using frame_selector_concept = plare::frame_selector_tag;
#endif
  std::vector<plare::index> select(plare::index length) const { return {0, length - 1}; }
  std::string name() const { return "ends"; }
};

static_assert(plare::check_frame_selector<my_frames>());
int main() { return 0; }
