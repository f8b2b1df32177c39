# Sourced by scripts/terrain-family-*.sh: the seven terrain families in the order of the
# config's `randomization.terrain.mix`, and
#   only F1=W1 F2=W2 …
# which prints the `--set randomization.terrain.mix.*` flags giving those families their
# weights and every other family 0.
FAMILIES=(flat bumps slopes stairs_up stairs_down obstacles waves)
only() {
  local f w kv out=()
  for f in "${FAMILIES[@]}"; do
    w=0.0
    for kv in "$@"; do [[ ${kv%%=*} == "$f" ]] && w=${kv#*=}; done
    out+=(--set "randomization.terrain.mix.$f=$w")
  done
  echo "${out[@]}"
}
