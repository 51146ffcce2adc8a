// Fixture of tests/tools/function_lengths_test.py: every function's length
// (lines from its name to its closing brace) is asserted there. {{{ braces
// in comments do not count.
#include <string>
#define BRACE_MACRO { /* a macro with a brace */
/* a block comment with an unmatched brace {
 */
namespace fixture {
namespace {

const char* kBraces = "}}} {";  // a string with braces
const char kOpen = '{';
const int kMillion = 1'000'000;
const int kTable[] = {1, 2, 3};

}  // namespace

// Four lines; the lambda inside counts toward it.
int WithLambda(int x) {
  auto f = [&](int y) { return x + y; };
  return f(1);
}

std::string WithRawString() {
  return R"json({"a": "}}", "b": [1, {2}]})json";
}

class Widget {
 public:
  Widget(int a) : a_(a), b_{a + 1} {
    if (a_ > 0) {
      b_ += 1;
    }
  }
  int Get() const { return a_; }
  struct Inner {
    int Twice(int v) { return 2 * v; }
  };

 private:
  int a_;
  int b_;
};

bool Widget2Operator(const Widget& w) {
  return w.Get() == 1;
}

// Twelve lines with a local struct and a string holding a brace.
int Long(int n) {
  struct Local {
    int v;
  };
  Local l{n};
  std::string s = "{";
  for (int i = 0; i < n; ++i) {
    l.v += i;
  }
  if (s.size() > 1) return 0;
  return l.v;
}

}  // namespace fixture
