// Test probe for `qm spy --gui`: runs lcm-spy's own main class (lcm.spy.Spy) in this JVM, then
// reads what its window shows, as a person would see it: the rows of its channel table (channel,
// type, count...) printed as "ROW <cell>|<cell>|...", and a screenshot of the whole screen as PNG.
// System properties: probe.out (the PNG), probe.wait_ms (how long to wait for rows naming every
// channel in probe.channels, comma-separated, each with a decoded type: a name ending in _t).
import java.awt.Component;
import java.awt.Container;
import java.awt.Rectangle;
import java.awt.Robot;
import java.awt.Toolkit;
import java.awt.Window;
import java.awt.image.BufferedImage;
import java.io.File;
import java.util.ArrayList;
import java.util.List;
import javax.imageio.ImageIO;
import javax.swing.JTable;
import javax.swing.SwingUtilities;

public class SpyProbe {
  static void tables(Component c, List<JTable> out) {
    if (c instanceof JTable) out.add((JTable) c);
    if (c instanceof Container)
      for (Component k : ((Container) c).getComponents()) tables(k, out);
  }

  static List<String> rows() throws Exception {
    final List<String> rows = new ArrayList<>();
    SwingUtilities.invokeAndWait(() -> {
      List<JTable> ts = new ArrayList<>();
      for (Window w : Window.getWindows())
        if (w.isShowing()) tables(w, ts);
      for (JTable t : ts)
        for (int r = 0; r < t.getRowCount(); r++) {
          StringBuilder b = new StringBuilder();
          for (int c = 0; c < t.getColumnCount(); c++) {
            if (c > 0) b.append('|');
            Object v = t.getValueAt(r, c);
            b.append(v == null ? "" : v.toString());
          }
          rows.add(b.toString());
        }
    });
    return rows;
  }

  static boolean complete(List<String> rows, String[] channels) {
    for (String ch : channels) {
      boolean found = false;
      for (String r : rows)
        if (r.startsWith(ch + "|") && r.split("\\|")[1].endsWith("_t")) found = true;
      if (!found) return false;
    }
    return true;
  }

  public static void main(String[] args) throws Exception {
    final String[] spyArgs = args;
    String out = System.getProperty("probe.out");
    long waitMs = Long.parseLong(System.getProperty("probe.wait_ms", "60000"));
    String[] channels = System.getProperty("probe.channels", "").split(",");
    Thread spy = new Thread(() -> {
      try {
        lcm.spy.Spy.main(spyArgs);
      } catch (Exception e) {
        e.printStackTrace();
      }
    });
    spy.setDaemon(true);
    spy.start();
    long deadline = System.currentTimeMillis() + waitMs;
    List<String> rows = new ArrayList<>();
    while (System.currentTimeMillis() < deadline) {
      rows = rows();
      if (complete(rows, channels)) break;
      Thread.sleep(200);
    }
    Thread.sleep(1500);  // a few table refreshes: rates filled in for the screenshot
    rows = rows();
    for (String r : rows) System.out.println("ROW " + r);
    Rectangle screen = new Rectangle(Toolkit.getDefaultToolkit().getScreenSize());
    BufferedImage img = new Robot().createScreenCapture(screen);
    ImageIO.write(img, "png", new File(out));
    System.out.println("SCREENSHOT " + out + " " + img.getWidth() + "x" + img.getHeight());
    System.out.flush();
    System.exit(complete(rows, channels) ? 0 : 3);
  }
}
