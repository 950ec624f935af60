// MmmLogDecode: decodes every event of an LCM log the way lcm-spy does (test helper of
// tests/test_spy.sh). The class of an event is looked up by its fingerprint in lcm-spy's own
// lcm.spy.LCMTypeDatabase, which scans the class path (LCM's jar and build/share/java/mmm_msg.jar),
// and built from the bytes with the class's byte[] constructor. Prints one line per channel:
//   CHANNEL TYPE decoded=N failed=M last: field=value ...
// where TYPE is "-" when no class on the class path has the event's fingerprint, and the last
// decoded message's scalar fields follow. Exit status: 0, or 1 when the log cannot be read,
// 2 on a usage error.
import java.io.EOFException;
import java.io.IOException;
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.util.Map;
import java.util.TreeMap;

public final class MmmLogDecode {
    private static final class Channel {
        String type = "-";
        long decoded, failed;
        Object last;
        String error;
    }

    private static long fingerprint(byte[] d) {
        long v = 0;
        for (int i = 0; i < 8 && i < d.length; i++)
            v = (v << 8) | (d[i] & 0xff);
        return v;
    }

    private static String scalars(Object o) throws IllegalAccessException {
        StringBuilder sb = new StringBuilder();
        for (Field f : o.getClass().getFields()) {
            if (Modifier.isStatic(f.getModifiers()))
                continue;
            Class<?> t = f.getType();
            if (t.isPrimitive() || t == String.class)
                sb.append(' ').append(f.getName()).append('=').append(f.get(o));
        }
        return sb.toString();
    }

    public static void main(String[] args) throws Exception {
        if (args.length != 1 || args[0].equals("--help") || args[0].equals("-h")) {
            System.err.println("usage: java -cp mmm_msg.jar:lcm.jar:. MmmLogDecode LOG");
            System.exit(args.length == 1 ? 0 : 2);
        }
        lcm.spy.LCMTypeDatabase db = new lcm.spy.LCMTypeDatabase();
        Map<String, Channel> chans = new TreeMap<>();
        lcm.logging.Log log;
        try {
            log = new lcm.logging.Log(args[0], "r");
        } catch (IOException e) {
            System.err.println("MmmLogDecode: error: " + args[0] + ": " + e.getMessage());
            System.exit(1);
            return;
        }
        long nev = 0;
        while (true) {
            lcm.logging.Log.Event ev;
            try {
                ev = log.readNext();
            } catch (EOFException e) {
                break;
            }
            nev++;
            Channel c = chans.computeIfAbsent(ev.channel, k -> new Channel());
            Class<?> cls = db.getClassByFingerprint(fingerprint(ev.data));
            if (cls == null) {
                c.failed++;
                continue;
            }
            c.type = cls.getName();
            try {
                c.last = cls.getConstructor(byte[].class).newInstance((Object) ev.data);
                c.decoded++;
            } catch (ReflectiveOperationException e) {
                c.failed++;
                c.error = String.valueOf(e.getCause() != null ? e.getCause() : e);
            }
        }
        log.close();
        System.out.println("events=" + nev);
        for (Map.Entry<String, Channel> e : chans.entrySet()) {
            Channel c = e.getValue();
            System.out.print(e.getKey() + " " + c.type + " decoded=" + c.decoded + " failed=" + c.failed);
            if (c.last != null)
                System.out.print(" last:" + scalars(c.last));
            if (c.error != null)
                System.out.print(" error: " + c.error);
            System.out.println();
        }
    }
}
