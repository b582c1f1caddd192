#pragma once
// std::visit over an action variant with one lambda per action.

namespace og::app {

template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

}  // namespace og::app
