# bash completion for cablecuectl (installed as /usr/share/bash-completion/completions/cablecuectl).
# The command and option lists are checked against `cablecuectl --help` by the unit test
# test_cablecuectl_completion.
_cablecuectl() {
  local cur prev words cword
  _init_completion || return
  local commands="status home enable start stop park disable quick-stop fault-reset reload set-weights inject sdo nmt"
  local globals="--socket --json --timeout --version --help"
  case "$prev" in
    --socket) _filedir; return ;;
    --timeout|--interval|--qp-failures|--stall-us|--stall-cycles|--bad-setpoints|--iteration-caps|\
    --output-weight|--state-weight|--terminal-state-weight|--input-weight) return ;;
  esac
  local i command=""
  for ((i = 1; i < cword; i++)); do
    case " $commands " in *" ${words[i]} "*) command=${words[i]}; break ;; esac
  done
  local options="$globals"
  case "$command" in
    status) options+=" --watch --interval" ;;
    set-weights) options+=" --output-weight --state-weight --terminal-state-weight --input-weight" ;;
    inject) options+=" --qp-failures --stall-us --stall-cycles --bad-setpoints --iteration-caps" ;;
    sdo)  # sdo read|write NODE INDEX SUB TYPE [VALUE]
      if [[ "$cur" != -* ]]; then
        case $((cword - i - 1)) in
          0) COMPREPLY=($(compgen -W "read write" -- "$cur")) ;;
          4) COMPREPLY=($(compgen -W "u8 i8 u16 i16 u32 i32 string" -- "$cur")) ;;
        esac
        return
      fi ;;
    nmt)  # nmt NODE start|stop|reset
      if [[ "$cur" != -* ]]; then
        if ((cword - i - 1 == 1)); then COMPREPLY=($(compgen -W "start stop reset" -- "$cur")); fi
        return
      fi ;;
  esac
  if [[ -z "$command" && "$cur" != -* ]]; then
    COMPREPLY=($(compgen -W "$commands" -- "$cur"))
  else
    COMPREPLY=($(compgen -W "$options" -- "$cur"))
  fi
}
complete -F _cablecuectl cablecuectl
