# shellcheck shell=bash
# Kaldi-style option parsing, sourced after the defaults are set:
#   . utils/parse_options.sh
# Turns "--foo-bar value" into foo_bar=value for every variable foo_bar that the caller defined,
# "--config file" sources a file of such assignments, and "--help" prints $help_message.
# An unknown option, a missing value, or a non-boolean value for a true/false variable is an error.
# Parsing stops at the first argument that does not start with "--" (or after a lone "--").

while true; do
  [ -z "${1:-}" ] && break
  case "$1" in
    --help|-h)
      if [ -z "${help_message:-}" ]; then echo "No help found." 1>&2; else printf "%s\n" "$help_message" 1>&2; fi
      exit 0 ;;
    --)
      shift; break ;;
    --*=*)
      echo "$0: options go as '--name value', not '--name=value' (got '$1')" 1>&2; exit 1 ;;
    --config)
      [ $# -ge 2 ] || { echo "$0: option --config needs a value" 1>&2; exit 1; }
      [ -f "$2" ] || { echo "$0: config file $2 does not exist" 1>&2; exit 1; }
      # shellcheck disable=SC1090
      . "$2" || { echo "$0: failed to source config file $2" 1>&2; exit 1; }
      shift 2 ;;
    --*)
      _po_name=${1#--}
      _po_name=${_po_name//-/_}
      if ! [[ "$_po_name" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]]; then
        echo "$0: invalid option name '$1'" 1>&2; exit 1
      fi
      # The variable must be defined (possibly empty) by the caller.
      [ -z "${!_po_name+defined}" ] && { echo "$0: invalid option $1" 1>&2; exit 1; }
      [ $# -ge 2 ] || { echo "$0: option $1 needs a value" 1>&2; exit 1; }
      _po_old=${!_po_name}
      if [ "$_po_old" = "true" ] || [ "$_po_old" = "false" ]; then
        if [ "$2" != "true" ] && [ "$2" != "false" ]; then
          echo "$0: option $1 takes true or false, got '$2'" 1>&2; exit 1
        fi
      fi
      printf -v "$_po_name" '%s' "$2"
      shift 2 ;;
    *)
      break ;;
  esac
done
unset _po_name _po_old
true
