# Sourced by the window workflow tests (after xvfb_display.sh): waiting for the window, the input
# actions (each counted in $actions), screenshots and quitting. The caller sets $name (its
# messages' prefix), $out (where screenshots go) and, once orthoguide runs, $app (its pid).
actions=0
wait_for_window() {
  for _ in $(seq 100); do xdotool search --name '^OrthoGuide$' >/dev/null 2>&1 && break; sleep 0.2; done
  xdotool search --name '^OrthoGuide$' >/dev/null || { echo "$name: no window appeared"; cat "$out/window.log"; exit 1; }
  sleep 8  # the sample loads and its surface is extracted
}
key() { xdotool keydown "$@"; sleep 0.15; xdotool keyup "$@"; sleep 0.4; actions=$((actions + 1)); }
click() { xdotool mousemove "$1" "$2"; sleep 0.2; xdotool mousedown 1; sleep 0.15; xdotool mouseup 1; sleep 0.6; actions=$((actions + 1)); }
type_text() { xdotool type --delay 25 "$1"; sleep 0.3; actions=$((actions + 1)); }
# A text field at (x, y) replaced by $3, Enter.
field() { click "$1" "$2"; key ctrl+a; key BackSpace; type_text "$3"; key Return; }
shot() { xdotool mousemove 800 560; sleep 0.3; import -window root "$out/$1.png"; echo "$name: $1 after $actions actions"; actions=0; }
# Ctrl+Q, and orthoguide must end by itself with status 0.
quit_window() {
  xdotool keydown ctrl; xdotool keydown q; sleep 0.2; xdotool keyup q; xdotool keyup ctrl
  for _ in $(seq 50); do kill -0 $app 2>/dev/null || break; sleep 0.2; done
  kill -0 $app 2>/dev/null && { echo "$name: orthoguide did not quit on Ctrl+Q"; exit 1; }
  wait $app || { echo "$name: orthoguide exited with $?"; exit 1; }
  app=
}
