#!/usr/bin/env bash
# The bash completion of cablecuectl (packaging/completion/cablecuectl.bash) offers exactly the
# commands and options `cablecuectl --help` lists, and completes a command line as a shell does.
# Usage: test_cablecuectl_completion.sh SOURCE_DIR CABLECUECTL
set -euo pipefail
src=$1
ctl=$2
completion=$src/packaging/completion/cablecuectl.bash
fail=0
xr() { tr "\n" " " | sed "s/ *$//"; }  # lines → one space-separated line
check() { if [ "$2" != "$3" ]; then echo "FAIL $1: expected [$2], got [$3]"; fail=1; else echo "ok   $1"; fi; }

# Subcommands of --help, in order.
help_commands=$("$ctl" --help | awk '/^Subcommands:/{on=1; next} on && /^  [a-z]/{print $1}' | xr)
listed=$(sed -n 's/^  local commands="\(.*\)"$/\1/p' "$completion")
check "commands" "$help_commands" "$listed"
options_of() { "$ctl" "$@" --help | grep -o -- '--[a-z][a-z-]*' | sort -u; }
# Offered after a command: its own options and the global ones.
complete_line() {
  bash -c '
    _init_completion() { cur=${COMP_WORDS[COMP_CWORD]}; prev=${COMP_WORDS[COMP_CWORD-1]};
                         words=("${COMP_WORDS[@]}"); cword=$COMP_CWORD; }
    _filedir() { :; }
    source "$1"; shift
    COMP_WORDS=("$@"); COMP_CWORD=$(($# - 1))
    _cablecuectl
    printf "%s\n" "${COMPREPLY[@]}"' _ "$completion" "$@" | sort -u | xr
}
for cmd in status set-weights inject; do
  expected=$( (options_of "$cmd"; options_of) | grep -v -- '--version' | sort -u | xr)
  got=$(complete_line cablecuectl "$cmd" -- | tr ' ' '\n' | grep -v -- '--version' | sort -u | xr)
  check "options of $cmd" "$expected" "$got"
done
check "a command from a prefix" "quick-stop" "$(complete_line cablecuectl qu)"
check "sdo's verbs" "read write" "$(complete_line cablecuectl sdo '')"
check "sdo read's types" "u16 u32 u8" "$(complete_line cablecuectl sdo read 3 0x6041 0 u)"
check "nmt's commands" "reset start stop" "$(complete_line cablecuectl nmt 3 '')"
check "after --socket PATH" "start status" "$(complete_line cablecuectl --socket /tmp/s sta)"
exit $fail
